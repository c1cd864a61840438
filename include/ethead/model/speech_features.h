// The per-frame speech conditions of the talking-head generators, at the
// motion frame rate (25 fps): content features (WavLM in the paper's
// configuration) for the cross-attention and emotion features (emotion2vec)
// for the AdaLN modulation. A clip of `n` samples gets
// round(n / 16000 · 25) frames (backbones/align.h), whatever the source.
//
// Sources:
//   content "wavlm"        WavLM hidden states from published weights (paper)
//   content "mel"          four log-Mel frames (10 ms hop) stacked per motion
//                          frame: (T, 4 · n_mels)
//   emotion "emotion2vec"  emotion2vec frame features from published weights (paper)
//   emotion "prosody"      per frame log2(F0 / 100 Hz), voicing, saliency,
//                          energy, its delta and 8 coarse Mel bands, plus the
//                          utterance's mean/std of log-F0 and energy, voiced
//                          fraction and mean saliency: (T, 19)
//   emotion "mase"         MASE's per-frame features take emotion2vec's place
//                          (ablation row "WavLM+MASE"): (T, D_mase)
//   emotion "none"         no emotion features (ablation row "WavLM"): (T, 0);
//                          the denoiser's AdaLN then has no condition
// Input enhancement (the paper's "Dual-Role Expressiveness Enhancement"): a
// third per-frame stream that modulates the emotion features through AdaLN
// before they modulate the decoder output (diffusion/denoiser.h):
//   enhancement "none"     off (the baseline)
//   enhancement "mase"     MASE's per-frame features (the paper): (T, D_mase)
//   enhancement "f0"       the normalised F0 (ablation row "F0 mod.
//                          emotion2vec"): per utterance, log2 F0 of the voiced
//                          frames standardised over them, 0 where unvoiced: (T, 1)
// The MASE speech encoder is an `ethead export-encoder` folder
// (`mase_encoder`). The featurizer computes its frames whenever one is named
// (the enhancement, the "mase" emotion source, and the output supervision
// L_emo read them) and records the encoder's identity in its config()
// (`mase_fingerprint`, `mase_model`); a trained checkpoint stores the
// encoder's weights too, so inference needs no export folder.
// The paper's sources need weights that are downloaded once and converted
// (scripts/convert_weights.py); "mel" and "prosody" need nothing and are what
// the tiny configuration, the demo and CI train on (docs/talking-head.md).
#ifndef ETHEAD_MODEL_SPEECH_FEATURES_H_
#define ETHEAD_MODEL_SPEECH_FEATURES_H_

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "ethead/audio/features.h"
#include "ethead/core/config.h"
#include "ethead/core/rates.h"
#include "ethead/mase/config.h"

namespace ethead::backbones {
class Embedder;
}
namespace ethead::mase {
class SpeechEncoder;
}

namespace ethead::model {

struct SpeechFeatureConfig {
  std::string content = "wavlm";        // "wavlm" | "mel"
  std::string emotion = "emotion2vec";  // "emotion2vec" | "prosody" | "mase" | "none"
  std::string enhancement = "none";     // "none" | "mase" | "f0"
  std::string mase_encoder;             // MASE export folder (ethead export-encoder)
  // Filled by the featurizer from the encoder it loaded (config()), kept in
  // checkpoints and caches: EncoderFingerprint of the export
  // ("sha256:<model.safetensors>;width:<D>") and its MaseConfig.
  std::string mase_fingerprint;
  std::optional<mase::MaseConfig> mase_model;
  std::string wavlm_weights;         // .safetensors (config.json beside it)
  std::string emotion2vec_weights;   // .safetensors
  std::string wavlm_layer = "last";  // hidden state: "last" or an index
  std::string emotion2vec_layer = "last";
  double fps = kMotionFps;
  // The audio front end of the "mel" and "prosody" sources (the keys of
  // configs/features.json). mel_stack() of its frames make one motion frame.
  audio::FeatureConfig front_end;
  template <typename V>
  void Fields(V& v) {
    v("content", content);
    v("emotion", emotion);
    v("enhancement", enhancement);
    v("mase_encoder", mase_encoder);
    v("mase_fingerprint", mase_fingerprint);
    v("mase_model", mase_model);
    v("wavlm_weights", wavlm_weights);
    v("emotion2vec_weights", emotion2vec_weights);
    v("wavlm_layer", wavlm_layer);
    v("emotion2vec_layer", emotion2vec_layer);
    v("fps", fps);
    v("front_end", front_end);
  }
  void Validate() const;
  // Front-end frames per motion frame: sample_rate / hop_length / fps,
  // rounded (4 at 16 kHz, a 160-sample hop and 25 fps); at least 1.
  int64_t mel_stack() const;
  bool uses_backbones() const { return content == "wavlm" || emotion == "emotion2vec"; }
  // A MASE encoder is named (its frames are computed).
  bool uses_mase() const { return !mase_encoder.empty() || mase_model.has_value(); }
};

// Features of one clip, on the CPU, float32.
struct SpeechFeatureFrames {
  at::Tensor content;      // (T, content_dim)
  at::Tensor emotion;      // (T, emotion_dim); (T, 0) for emotion "none"
  at::Tensor enhancement;  // (T, enhancement_dim), undefined for enhancement "none"
  at::Tensor mase;         // (T, D_mase) raw MASE frames, undefined without an encoder
};

// The fewest samples at 16 kHz an utterance may have: one receptive field of
// WavLM's and emotion2vec's convolutional front end (25 ms).
inline constexpr int64_t kMinSamples = 400;

// Throws ethead::Error naming `origin` when the 16 kHz signal is empty, holds
// a NaN/Inf sample or is shorter than kMinSamples.
void CheckUtterance(const float* signal, int64_t n, const std::string& origin);
// Decodes and resamples `path` to 16 kHz mono (audio::LoadAudio) and checks
// it (CheckUtterance); errors name the file.
std::vector<float> LoadUtterance(const std::string& path);

class SpeechFeaturizer {
 public:
  // Loads the backbones the config names onto `device` ("auto|cpu|cuda[:N]")
  // and the MASE encoder: `encoder` when given (a checkpoint's, where the
  // model was loaded), else the export folder `mase_encoder`, onto `device`
  // too. A config that already holds a `mase_fingerprint` (a resumed run's)
  // must match the folder's. Features come back on the CPU.
  SpeechFeaturizer(const SpeechFeatureConfig& config, const std::string& device = "auto",
                   std::shared_ptr<const mase::SpeechEncoder> encoder = nullptr);
  ~SpeechFeaturizer();
  SpeechFeaturizer(const SpeechFeaturizer&) = delete;
  SpeechFeaturizer& operator=(const SpeechFeaturizer&) = delete;

  // signal: n samples of 16 kHz mono audio (n >= 400, 25 ms). Thread-safe for
  // the "mel" / "prosody" sources; backbones run one call at a time.
  SpeechFeatureFrames Compute(const float* signal, int64_t n) const;
  int64_t content_dim() const;
  int64_t emotion_dim() const;
  int64_t enhancement_dim() const;  // 0 for enhancement "none"
  int64_t mase_dim() const;         // 0 without a MASE encoder
  // The config with mase_fingerprint and mase_model filled in.
  const SpeechFeatureConfig& config() const;
  // The MASE encoder (null without one).
  std::shared_ptr<const mase::SpeechEncoder> mase_encoder() const;
  // The backbones behind the "wavlm" / "emotion2vec" sources (null for a
  // parameter-free source): fine-tuning trains them in the loop, and a
  // fine-tuned checkpoint loads its weights into them.
  backbones::Embedder* content_backbone() const;
  backbones::Embedder* emotion_backbone() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Feature widths of the parameter-free sources.
int64_t MelContentDim(const SpeechFeatureConfig& config);
inline constexpr int64_t kProsodyDim = 19;
inline constexpr int64_t kF0EnhancementDim = 1;

// A checkpoint's MASE encoder: the tensors under this prefix of
// model.safetensors, its MaseConfig in features.mase_model.
inline constexpr const char* kMaseEncoderPrefix = "mase.";

}  // namespace ethead::model

#endif  // ETHEAD_MODEL_SPEECH_FEATURES_H_
