// The optimiser of the training runs: AdamW exactly as torch.optim.AdamW
// (decoupled weight decay p ← p·(1 − lr·λ), bias-corrected moments,
// denominator √v / √(1 − β₂ᵗ) + ε), a linear warm-up then constant or cosine
// learning rate, and global-norm gradient clipping done on the device (no
// host synchronisation; torch.nn.utils.clip_grad_norm_'s arithmetic).
//
// The state is plain named tensors, so a checkpoint stores it beside the
// model under the parameters' own names and a resumed run continues bit for
// bit.
#ifndef ETHEAD_TRAIN_OPTIMIZER_H_
#define ETHEAD_TRAIN_OPTIMIZER_H_

#include <ATen/core/Tensor.h>

#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/io/npy.h"

namespace ethead::train {

struct OptimizerConfig {
  double lr = 1e-4;
  double beta1 = 0.9, beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.01;  // torch.optim.AdamW's default
  int64_t warmup_steps = 5000;
  std::string schedule =
      "constant";          // after warm-up: "constant" | "cosine" (to 0 at the last step)
  double grad_clip = 1.0;  // global L2 norm; <= 0 disables
  // DINO's parameter groups (utils.get_params_groups): no weight decay for
  // biases (names ending in ".bias") and other 1-D parameters (LayerNorm
  // weights); false decays every parameter, as one torch.optim.AdamW group.
  bool no_decay_bias_and_norm = false;
  template <typename V>
  void Fields(V& v) {
    v("lr", lr);
    v("beta1", beta1);
    v("beta2", beta2);
    v("eps", eps);
    v("weight_decay", weight_decay);
    v("warmup_steps", warmup_steps);
    v("schedule", schedule);
    v("grad_clip", grad_clip);
    v("no_decay_bias_and_norm", no_decay_bias_and_norm);
  }
  void Validate() const;
};

// Learning rate of optimiser step `step` (1-based) of `total`: lr · step /
// warmup during warm-up, then lr or the cosine decay.
double LearningRate(const OptimizerConfig& config, int64_t step, int64_t total);

class AdamW {
 public:
  // `params`: (name, parameter) pairs; only those with requires_grad are updated.
  // The decay of each is fixed here (OptimizerConfig::no_decay_bias_and_norm).
  AdamW(std::vector<std::pair<std::string, at::Tensor>> params, OptimizerConfig config);

  // Scales the gradients so their global L2 norm is at most grad_clip and
  // returns that norm before clipping, as a 0-dim device tensor (read it only
  // when logging). Undefined gradients count as zero.
  at::Tensor ClipGradients();
  // One update with learning rate `lr`; parameters without a gradient are skipped.
  void Step(double lr);
  void ZeroGrad();
  int64_t steps() const { return steps_; }

  // "exp_avg.<name>", "exp_avg_sq.<name>" on the CPU, and the step count.
  io::TensorMap StateTensors() const;
  void LoadState(const io::TensorMap& state, int64_t steps, const std::string& origin);

 private:
  struct Slot {
    std::string name;
    at::Tensor param, exp_avg, exp_avg_sq;
    double weight_decay;  // the config's, or 0 for a bias / norm under no_decay_bias_and_norm
  };
  std::vector<Slot> slots_;
  OptimizerConfig config_;
  int64_t steps_ = 0;
};

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_OPTIMIZER_H_
