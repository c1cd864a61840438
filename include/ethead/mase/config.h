// The configuration of MASE, the motion-aligned speech encoder (the paper's
// "Motion-Aligned Speech Encoder", Algorithm 1 and appendix), pre-trained by
// audio-visual self-distillation with emotion-aware masking. One struct holds
// the geometry of both branches, the fusion, the DINO head, the masking and
// the student/teacher settings; configs/mase.json is the paper configuration
// (under its "model" key), configs/mase_tiny.json the one tests and the CPU
// demo use. docs/mase.md gives every value's source.
#ifndef ETHEAD_MASE_CONFIG_H_
#define ETHEAD_MASE_CONFIG_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ethead/audio/mel.h"
#include "ethead/core/config.h"

namespace ethead::mase {

// The audio branch: the log-Mel window cut into patch_time x patch_freq
// patches (Audio-MAE's 16 x 16), a ViT of `depth` blocks x `heads` heads.
struct MaseAudioConfig {
  audio::MelConfig mel;  // the front end (configs/features.json's "mel")
  int64_t patch_time = 16;
  int64_t patch_freq = 16;
  int64_t depth = 12;
  int64_t heads = 12;
  // Dataset statistics of the log-Mel; the model feeds (mel - mean) / (2 std)
  // (Audio-MAE). null: the log-Mel enters unnormalised (pretrain fills them).
  std::optional<double> mel_mean, mel_std;
  template <typename V>
  void Fields(V& v) {
    v("mel", mel);
    v("patch_time", patch_time);
    v("patch_freq", patch_freq);
    v("depth", depth);
    v("heads", heads);
    v("mel_mean", mel_mean);
    v("mel_std", mel_std);
  }
};

// The visual branch: RGB face crops of image_size^2 pixels cut into tubelets
// of tubelet_frames x patch_size x patch_size (VideoMAE).
struct MaseVisualConfig {
  int64_t image_size = 112;
  int64_t tubelet_frames = 4;
  int64_t patch_size = 16;
  int64_t depth = 12;
  int64_t heads = 12;
  template <typename V>
  void Fields(V& v) {
    v("image_size", image_size);
    v("tubelet_frames", tubelet_frames);
    v("patch_size", patch_size);
    v("depth", depth);
    v("heads", heads);
  }
};

// The fusion: `depth` pre-LN decoder blocks in which the audio tokens attend
// to themselves and to the visual tokens (or the placeholder tokens).
struct MaseFusionConfig {
  int64_t depth = 2;
  int64_t heads = 12;
  // Learnable tokens that stand in for the visual sequence (modality dropout,
  // the audio-only variant, the speech encoder). null: one per visual time step.
  std::optional<int64_t> placeholder_tokens;
  template <typename V>
  void Fields(V& v) {
    v("depth", depth);
    v("heads", heads);
    v("placeholder_tokens", placeholder_tokens);
  }
};

// DINO's projection head on the fused CLS token.
struct DinoHeadConfig {
  int64_t out_dim = 65536;
  int64_t hidden_dim = 2048;
  int64_t bottleneck_dim = 256;
  int64_t layers = 3;
  bool norm_last_layer = true;  // weight_g of the last layer fixed to 1
  template <typename V>
  void Fields(V& v) {
    v("out_dim", out_dim);
    v("hidden_dim", hidden_dim);
    v("bottleneck_dim", bottleneck_dim);
    v("layers", layers);
    v("norm_last_layer", norm_last_layer);
  }
};

struct MaseMaskingConfig {
  std::string audio_masking = "emotion";  // emotion | uniform
  double audio_mask_ratio = 0.6;
  double saliency_temperature = 1.0;       // softmax(saliency / temperature)
  double uniform_weight = 0.5;             // mixture weight of the uniform distribution
  std::string visual_masking = "emotion";  // emotion | random
  double visual_ratio_start = 0.1;
  double visual_ratio_end = 0.6;
  double candidate_factor = 1.5;  // candidates = round(K * factor), at most N_v
  // The prosody encoder (1D convolutions over the |z| trajectory) and its InfoNCE.
  int64_t prosody_channels = 64;
  int64_t prosody_kernel = 5;
  int64_t prosody_layers = 3;
  double prosody_temperature = 0.1;
  template <typename V>
  void Fields(V& v) {
    v("audio_masking", audio_masking);
    v("audio_mask_ratio", audio_mask_ratio);
    v("saliency_temperature", saliency_temperature);
    v("uniform_weight", uniform_weight);
    v("visual_masking", visual_masking);
    v("visual_ratio_start", visual_ratio_start);
    v("visual_ratio_end", visual_ratio_end);
    v("candidate_factor", candidate_factor);
    v("prosody_channels", prosody_channels);
    v("prosody_kernel", prosody_kernel);
    v("prosody_layers", prosody_layers);
    v("prosody_temperature", prosody_temperature);
  }
};

// Student / teacher self-distillation (DINO, iBOT).
struct MaseDistillationConfig {
  double ema_momentum = 0.996;        // teacher EMA momentum at step 0
  double ema_momentum_final = 0.996;  // cosine schedule to this (DINO); equal: constant
  double student_temp = 0.1;
  double teacher_temp = 0.04;
  double teacher_temp_start = 0.04;       // linear warm-up from this ...
  int64_t teacher_temp_warmup_steps = 0;  // ... over these steps (DINO's warm-up)
  double centre_momentum = 0.9;
  double modality_dropout = 0.3;  // per sample and network: visual -> placeholders
  double reg_weight = 1.0;
  double cls_weight = 1.0;
  double prosody_weight = 1.0;
  template <typename V>
  void Fields(V& v) {
    v("ema_momentum", ema_momentum);
    v("ema_momentum_final", ema_momentum_final);
    v("student_temp", student_temp);
    v("teacher_temp", teacher_temp);
    v("teacher_temp_start", teacher_temp_start);
    v("teacher_temp_warmup_steps", teacher_temp_warmup_steps);
    v("centre_momentum", centre_momentum);
    v("modality_dropout", modality_dropout);
    v("reg_weight", reg_weight);
    v("cls_weight", cls_weight);
    v("prosody_weight", prosody_weight);
  }
};

struct MaseConfig {
  int64_t window_frames = 64;  // video frames at 25 fps per training window
  int64_t width = 768;         // of both branches and the fusion
  double mlp_ratio = 4.0;
  bool visual_branch = true;  // false: the audio-only variant
  MaseAudioConfig audio;
  MaseVisualConfig visual;
  MaseFusionConfig fusion;
  DinoHeadConfig head;
  MaseMaskingConfig masking;
  MaseDistillationConfig distillation;

  template <typename V>
  void Fields(V& v) {
    v("window_frames", window_frames);
    v("width", width);
    v("mlp_ratio", mlp_ratio);
    v("visual_branch", visual_branch);
    v("audio", audio);
    v("visual", visual);
    v("fusion", fusion);
    v("head", head);
    v("masking", masking);
    v("distillation", distillation);
  }
  // Throws ethead::Error naming the key and its value: a patch grid that does
  // not divide the window, heads that do not divide the width, ratios outside
  // (0, 1), unknown masking kinds, ...
  void Validate() const;

  // Derived geometry.
  int64_t MelPerFrame() const;        // log-Mel frames per video frame (4)
  int64_t MelFrames() const;          // window_frames * MelPerFrame() (256)
  int64_t TimePatches() const;        // MelFrames() / patch_time (16)
  int64_t FreqPatches() const;        // n_mels / patch_freq (8)
  int64_t AudioTokens() const;        // TimePatches() * FreqPatches() (128)
  int64_t VisualTimeSteps() const;    // window_frames / tubelet_frames (16)
  int64_t VisualSide() const;         // image_size / patch_size (7)
  int64_t VisualTokens() const;       // VisualTimeSteps() * VisualSide()^2 (784)
  int64_t PlaceholderTokens() const;  // fusion.placeholder_tokens or VisualTimeSteps()
  int64_t AudioMasked() const;        // round(audio_mask_ratio * AudioTokens())
};

// A MASE config file: {"model": {...}} (a pretraining config adds sibling
// sections, e.g. "train", which this reads past). `sets` are "model.a.b=v"
// assignments applied after the file; errors name the file and the key.
MaseConfig LoadMaseModelConfig(const std::string& file, const std::vector<std::string>& sets = {});

}  // namespace ethead::mase

#endif  // ETHEAD_MASE_CONFIG_H_
