// Training of the two cascaded generators (paper, "Training Losses" and
// "Implementation Details"): the facade behind `ethead train`.
//
// One step draws a batch of windows (data/motion_dataset.h), noises the
// window frames of both motions at one diffusion step per window, predicts
// the clean face motion and then the clean head motion conditioned on the
// face motion of the same frames, and minimises TalkingHeadLosses (L_base,
// the face vertex terms through the differentiable FLAME LBS, the head
// rotation terms) with AdamW, warm-up and gradient clipping; bf16 autocast on
// CUDA. Every `log_every` steps one JSONL record goes to <run>/log.jsonl;
// every `validate_every` steps the validation clips are sampled end to end
// and scored with the paper's metrics (the first validation also scores the
// mean-motion and zero-motion baselines); every `checkpoint_every` steps a
// checkpoint folder <run>/checkpoints/step_<N> is written atomically.
// `resume` continues from the newest checkpoint bit for bit (same windows,
// noise, dropout draws and optimiser state).
#ifndef ETHEAD_TRAIN_TRAINER_H_
#define ETHEAD_TRAIN_TRAINER_H_

#include <memory>
#include <string>

#include "ethead/core/config.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/diffusion/losses.h"
#include "ethead/diffusion/schedule.h"
#include "ethead/metrics/evaluator.h"
#include "ethead/model/talking_head_model.h"
#include "ethead/train/loop.h"
#include "ethead/train/optimizer.h"

namespace ethead::latent {
class LatentSpace;
}

namespace ethead::train {

// The "train" section of configs/talking_head*.json: the loop's keys
// (train/loop.h) and the generators' own.
struct TrainLoopConfig : LoopConfig {
  TrainLoopConfig() { steps = 50000; }
  bool bf16 = true;  // autocast to bfloat16 on CUDA (CPU runs stay float32)
  // The head generator's face condition during training: "gt" (the ground
  // truth face motion of the window, teacher forcing) or "pred" (the face
  // generator's x̂₀ of this step, detached).
  std::string head_condition = "gt";
  // The speech backbones: "frozen" (features computed once per clip, or read
  // from an `ethead prep 3d` cache) or "finetune", the paper's second mode:
  // WavLM's projection and Transformer and emotion2vec's last
  // `emotion2vec_blocks` blocks train in the loop on each window's audio, and
  // the checkpoints carry their weights (inference uses them).
  std::string backbones = "frozen";
  int64_t emotion2vec_blocks = 6;
  int64_t validate_every = 5000;
  int64_t val_clips = 32;  // the first N validation clips (sorted by name); 0 = all
  int64_t val_batch = 16;
  diffusion::SamplerConfig val_sampler = DefaultValSampler();
  template <typename V>
  void Fields(V& v) {
    LoopConfig::Fields(v);
    v("bf16", bf16);
    v("head_condition", head_condition);
    v("backbones", backbones);
    v("emotion2vec_blocks", emotion2vec_blocks);
    v("validate_every", validate_every);
    v("val_clips", val_clips);
    v("val_batch", val_batch);
    v("val_sampler", val_sampler);
  }
  void Validate() const;
  static diffusion::SamplerConfig DefaultValSampler();
};

// Output supervision (the paper's "Dual-Role Expressiveness Enhancement"):
//   L_emo = 2 − cos(E_sp(a), E_fm(ê)) − cos(E_sp(a), E_hm(p̂))
// on the generators' x̂₀ of each training window's T_w frames, de-normalised
// to physical units (expression, jaw radians; the head in 6D), E_sp the
// frozen MASE encoder of model.features.mase_encoder, E_fm and E_hm the
// frozen motion encoders of an `ethead train-latent` run trained against that
// same encoder (fingerprints compared). Added to the loss with weight
// lambda_emo; off when lambda_emo is 0.
struct OutputSupervisionConfig {
  std::string latent;       // train-latent run folder or checkpoint
  double lambda_emo = 0.0;  // weight of L_emo (docs/ethead.md: the sweep)
  template <typename V>
  void Fields(V& v) {
    v("latent", latent);
    v("lambda_emo", lambda_emo);
  }
  void Validate() const;
  bool enabled() const { return lambda_emo > 0; }
};

// configs/talking_head.json: {"model": ..., "losses": ..., "train": ...,
// "metrics": ..., "output_supervision": ...}.
struct RunConfig {
  model::TalkingHeadConfig model;
  diffusion::LossWeights losses;
  TrainLoopConfig train;
  metrics::MetricsConfig metrics;
  OutputSupervisionConfig output_supervision;
  template <typename V>
  void Fields(V& v) {
    v("model", model);
    v("losses", losses);
    v("train", train);
    v("metrics", metrics);
    v("output_supervision", output_supervision);
  }
  // Cross-section checks (L_emo needs a MASE encoder); each section validates itself.
  void Validate() const;
};

// L_emo of predicted windows (OutputSupervisionConfig): face_pred (B, L, 50 + J)
// and head_pred (B, L, 6) in the network's normalised space, mase (B, L, D)
// raw MASE frames of the same slots; the last `window` slots are scored.
// Differentiable w.r.t. the predictions; the latent space stays frozen.
at::Tensor EmoSupervisionLoss(const latent::LatentSpace& space, const model::MotionStats& stats,
                              const at::Tensor& face_pred, const at::Tensor& head_pred,
                              const at::Tensor& mase, int64_t window);

// RunOptions (output, resume, distributed) and the generators' inputs.
struct TrainOptions : RunOptions {
  std::string data;       // training clips (folder tree)
  std::string val;        // validation clips; empty = no validation
  std::string cache;      // `ethead prep 3d` cache of `data`; empty = compute on load
  std::string val_cache;  // the same for `val`
};

RunResult Train(const RunConfig& config, const TrainOptions& options);

// Scores a model's samples of `clips` with the paper's metrics: every clip
// generated whole (sliding windows), cut to its length, FLAME vertices at
// zero head pose. `flame` and `regions` are the run's FLAME source.
metrics::MetricsReport EvaluateModel(model::TalkingHeadModel& model,
                                     const std::vector<data::MotionClip>& clips,
                                     const diffusion::SamplerConfig& sampler, uint64_t seed,
                                     int64_t batch, const flame::FlameModel& flame,
                                     const flame::FlameRegions& regions,
                                     const metrics::MetricsConfig& metrics);

// The same metrics for constant predictions: "mean" (the mean motion of
// `train`) or "zero" (zero expression, jaw and head rotation).
metrics::MetricsReport EvaluateBaseline(const std::string& kind,
                                        const std::vector<data::MotionClip>& train,
                                        const std::vector<data::MotionClip>& clips,
                                        const flame::FlameModel& flame,
                                        const flame::FlameRegions& regions,
                                        const metrics::MetricsConfig& metrics);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_TRAINER_H_
