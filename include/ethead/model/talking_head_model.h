// The trained talking-head model as one object: the configuration that built
// it (speech features, the two denoisers, schedule, FLAME source), the
// cascade of diffusion generators, and the motion statistics. It converts the
// network's normalised motion into FLAME parameters and is what a checkpoint
// folder holds (model.safetensors: generator parameters and buffers under
// their module names plus "stats.*"; config.json: TalkingHeadConfig under
// "model"). Training writes it; inference (the pipeline) reads it; both
// sample it through SampleSequences, the one batched sampling path.
#ifndef ETHEAD_MODEL_TALKING_HEAD_MODEL_H_
#define ETHEAD_MODEL_TALKING_HEAD_MODEL_H_

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/diffusion/generator.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/regions.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/npy.h"
#include "ethead/model/motion_stats.h"
#include "ethead/model/speech_features.h"

namespace ethead::model {

// Where the FLAME model and its vertex regions come from: .npz files
// (scripts/convert_flame.py), or "synthetic" for the project's synthetic model
// of the official shapes (what the synthetic corpus is made with).
struct FlameSource {
  std::string model = "synthetic";
  std::string regions = "synthetic";
  int64_t synthetic_seed = 0;
  template <typename V>
  void Fields(V& v) {
    v("model", model);
    v("regions", regions);
    v("synthetic_seed", synthetic_seed);
  }
  void Validate() const;
  flame::FlameModel LoadModel() const;
  flame::FlameRegions LoadRegions(int64_t num_vertices) const;
};

struct TalkingHeadConfig {
  SpeechFeatureConfig features;
  FlameSource flame;
  int64_t jaw_dims = 1;  // 1: jaw pitch (paper), 3: full axis-angle
  int64_t window = 32;   // T_w: frames each generator samples per window
  int64_t prefix = 4;    // T_p: frames of the previous window each window continues
  // The two denoisers' architectures (and input widths); their motion widths,
  // window, prefix and timesteps come from this config: FaceDenoiser(),
  // HeadDenoiser().
  diffusion::DenoiserConfig face, head;
  diffusion::ScheduleConfig schedule;  // num_timesteps: T of both generators
  template <typename V>
  void Fields(V& v) {
    v("features", features);
    v("flame", flame);
    v("jaw_dims", jaw_dims);
    v("window", window);
    v("prefix", prefix);
    v("face", face);
    v("head", head);
    v("schedule", schedule);
  }
  void Validate() const;
  // Sets the denoisers' content_dim / emotion_dim / enhancement_dim to the
  // feature widths.
  void SetFeatureDims(int64_t content_dim, int64_t emotion_dim, int64_t enhancement_dim = 0);
  // The face denoiser in full: motion 50 + jaw_dims, no motion condition.
  diffusion::DenoiserConfig FaceDenoiser() const;
  // The head denoiser in full: motion 6 (6D), conditioned on the face motion.
  diffusion::DenoiserConfig HeadDenoiser() const;
  int64_t face_dim() const;  // 50 + jaw_dims
};

// FLAME parameters of a batch of generated sequences.
struct FlameMotion {
  at::Tensor exp;   // (B, N, 50)
  at::Tensor jaw;   // (B, N, 3) axis-angle
  at::Tensor neck;  // (B, N, 3) axis-angle
};

// Where a fine-tuned run (train.backbones "finetune") stores its backbones'
// weights in model.safetensors: these prefixes, then the names of the
// backbone's weights file.
inline constexpr const char* kContentBackbonePrefix = "backbones.content.";
inline constexpr const char* kEmotionBackbonePrefix = "backbones.emotion.";

// One utterance's conditioning at the motion frame rate, as the network sees
// it (standardised with the model's statistics, on any device).
struct UtteranceInputs {
  at::Tensor content;      // (T, content_dim)
  at::Tensor emotion;      // (T, emotion_dim)
  at::Tensor shape;        // (100,) the subject's FLAME shape
  at::Tensor enhancement;  // (T, enhancement_dim), required iff the model has input enhancement
};

class TalkingHeadModel {
 public:
  TalkingHeadModel(TalkingHeadConfig config, MotionStats stats);

  // Reads a checkpoint folder (io/checkpoint.h) onto `device`; errors name the
  // folder and what does not fit.
  static TalkingHeadModel Load(const std::string& checkpoint_dir, const c10::Device& device);

  // Parameters, buffers and statistics, by name, as stored in model.safetensors.
  io::TensorMap Tensors() const;
  void LoadTensors(const io::TensorMap& tensors, const std::string& origin);
  void To(const c10::Device& device);

  // Normalised network motion -> FLAME parameters: face (B, N, 50 + J),
  // head (B, N, 6).
  FlameMotion ToFlame(const at::Tensor& face, const at::Tensor& head) const;

  // The speech features this model was trained on (config().features), on
  // `device`, with a fine-tuned run's backbone weights in place of the
  // published ones. Throws naming the checkpoint when the sources' widths
  // differ from the model's.
  std::unique_ptr<SpeechFeaturizer> MakeFeaturizer(const std::string& device) const;

  // Samples one batch of utterances: their inputs padded to the longest by
  // repeating the last frame (lengths masked), both generators sampled over
  // every window on the model's device, converted to FLAME and cut to each
  // utterance's length. Returns CPU sequences (exp (T_i, 50), jaw (T_i, 3),
  // neck (T_i, 3), shape (100), fps of the model) in input order. Call it under
  // InferenceMode; the generators must be in eval mode.
  std::vector<flame::FlameSequence> SampleSequences(const std::vector<UtteranceInputs>& batch,
                                                    const diffusion::SamplerConfig& sampler,
                                                    const diffusion::SampleOptions& options);

  const TalkingHeadConfig& config() const { return config_; }
  const MotionStats& stats() const { return stats_; }
  // The MASE speech encoder a checkpoint carries (kMaseEncoderPrefix tensors
  // and features.mase_model), or null.
  std::shared_ptr<const mase::SpeechEncoder> mase_encoder() const { return mase_; }
  // Stores `encoder` with the model (Tensors() then holds its weights under
  // kMaseEncoderPrefix); the trainer passes its featurizer's.
  void SetMaseEncoder(std::shared_ptr<const mase::SpeechEncoder> encoder) {
    mase_ = std::move(encoder);
  }
  // The fine-tuned backbones' tensors of a loaded checkpoint (kContentBackbonePrefix,
  // kEmotionBackbonePrefix names; CPU); empty for a frozen-backbone run.
  const io::TensorMap& backbone_tensors() const { return backbone_tensors_; }
  diffusion::TalkingHeadGenerator& generator() { return generator_; }
  const diffusion::TalkingHeadGenerator& generator() const { return generator_; }

 private:
  TalkingHeadConfig config_;
  MotionStats stats_;
  diffusion::TalkingHeadGenerator generator_{nullptr};
  io::TensorMap backbone_tensors_;
  std::shared_ptr<const mase::SpeechEncoder> mase_;
  std::string origin_;  // the checkpoint folder it was loaded from ("" if built)
};

}  // namespace ethead::model

#endif  // ETHEAD_MODEL_TALKING_HEAD_MODEL_H_
