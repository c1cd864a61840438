// The trained talking-head model as one object: the configuration that built
// it (speech features, the two denoisers, schedule, FLAME source), the
// cascade of diffusion generators, and the motion statistics. It converts the
// network's normalised motion into FLAME parameters and is what a checkpoint
// folder holds (model.safetensors: generator parameters and buffers under
// their module names plus "stats.*"; config.json: TalkingHeadConfig under
// "model"). Training writes it; inference (the pipeline) reads it.
#ifndef ETHEAD_TRAIN_TALKING_HEAD_MODEL_H_
#define ETHEAD_TRAIN_TALKING_HEAD_MODEL_H_

#include <ATen/core/Tensor.h>

#include <string>

#include "ethead/core/config.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/data/speech_features.h"
#include "ethead/diffusion/generator.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/regions.h"
#include "ethead/io/npy.h"

namespace ethead::train {

// Where the FLAME model and its vertex regions come from: .npz files
// (tools/convert_flame.py), or "synthetic" for the project's synthetic model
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
  data::SpeechFeatureConfig features;
  FlameSource flame;
  int64_t jaw_dims = 1;  // 1: jaw pitch (paper), 3: full axis-angle
  diffusion::DenoiserConfig face = FaceDefaults();
  diffusion::DenoiserConfig head = HeadDefaults();
  diffusion::ScheduleConfig schedule;
  template <typename V>
  void Fields(V& v) {
    v("features", features);
    v("flame", flame);
    v("jaw_dims", jaw_dims);
    v("face", face);
    v("head", head);
    v("schedule", schedule);
  }
  // Cross-checks the parts: face.motion_dim = 50 + jaw_dims, head.motion_dim
  // = 6, head.cond_motion_dim = face.motion_dim, equal windows and steps.
  void Validate() const;
  // Sets the denoisers' content_dim / emotion_dim to the feature widths.
  void SetFeatureDims(int64_t content_dim, int64_t emotion_dim);
  static diffusion::DenoiserConfig FaceDefaults();
  static diffusion::DenoiserConfig HeadDefaults();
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

class TalkingHeadModel {
 public:
  TalkingHeadModel(TalkingHeadConfig config, data::MotionStats stats);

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

  const TalkingHeadConfig& config() const { return config_; }
  const data::MotionStats& stats() const { return stats_; }
  // The fine-tuned backbones' tensors of a loaded checkpoint (kContentBackbonePrefix,
  // kEmotionBackbonePrefix names; CPU); empty for a frozen-backbone run.
  const io::TensorMap& backbone_tensors() const { return backbone_tensors_; }
  diffusion::TalkingHeadGenerator& generator() { return generator_; }
  const diffusion::TalkingHeadGenerator& generator() const { return generator_; }

 private:
  TalkingHeadConfig config_;
  data::MotionStats stats_;
  diffusion::TalkingHeadGenerator generator_{nullptr};
  io::TensorMap backbone_tensors_;
};

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_TALKING_HEAD_MODEL_H_
