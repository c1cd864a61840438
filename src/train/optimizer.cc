#include "ethead/train/optimizer.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>
#include <torch/version.h>

#include <cmath>
#include <map>

#include "ethead/core/error.h"

namespace ethead::train {

void OptimizerConfig::Validate() const {
  ETHEAD_CHECK(lr > 0, "lr: must be positive, got ", lr);
  ETHEAD_CHECK(beta1 >= 0 && beta1 < 1, "beta1: must be in [0, 1), got ", beta1);
  ETHEAD_CHECK(beta2 >= 0 && beta2 < 1, "beta2: must be in [0, 1), got ", beta2);
  ETHEAD_CHECK(eps > 0, "eps: must be positive, got ", eps);
  ETHEAD_CHECK(weight_decay >= 0, "weight_decay: must be >= 0, got ", weight_decay);
  ETHEAD_CHECK(warmup_steps >= 0, "warmup_steps: must be >= 0, got ", warmup_steps);
  ETHEAD_CHECK(schedule == "constant" || schedule == "cosine",
               "schedule: expected \"constant\" or \"cosine\", got \"", schedule, "\"");
}

double LearningRate(const OptimizerConfig& c, int64_t step, int64_t total) {
  if (c.warmup_steps > 0 && step <= c.warmup_steps)
    return c.lr * static_cast<double>(step) / static_cast<double>(c.warmup_steps);
  if (c.schedule == "constant" || total <= c.warmup_steps) return c.lr;
  const double progress = static_cast<double>(step - c.warmup_steps) /
                          static_cast<double>(std::max<int64_t>(total - c.warmup_steps, 1));
  return c.lr * 0.5 * (1.0 + std::cos(M_PI * std::min(progress, 1.0)));
}

AdamW::AdamW(std::vector<std::pair<std::string, at::Tensor>> params, OptimizerConfig config)
    : config_(std::move(config)) {
  config_.Validate();
  for (auto& [name, p] : params) {
    if (!p.requires_grad()) continue;
    const bool bias = name.size() >= 5 && name.compare(name.size() - 5, 5, ".bias") == 0;
    const bool exempt = config_.no_decay_bias_and_norm && (bias || p.dim() == 1);
    slots_.push_back(
        {name, p, at::zeros_like(p), at::zeros_like(p), exempt ? 0.0 : config_.weight_decay});
  }
  ETHEAD_CHECK(!slots_.empty(), "optimiser: no trainable parameter");
}

// The updates below go through the multi-tensor (_foreach) kernels: a handful of
// launches for all parameters instead of several per parameter, which left the GPU
// waiting on the host (a MASE step launched ~4,000 optimiser kernels; docs/mase-training.md).
// Their arithmetic per element is that of the single-tensor ops (on the CPU they
// are a loop over them), so the results do not change.
at::Tensor AdamW::ClipGradients() {
  at::NoGradGuard no_grad;
  std::vector<at::Tensor> grads;
  for (auto& s : slots_)
    if (s.param.grad().defined()) grads.push_back(s.param.grad());
  if (grads.empty()) return at::zeros({}, slots_.front().param.options().dtype(at::kDouble));
  const at::Tensor total = at::stack(at::_foreach_norm(grads)).to(at::kDouble).norm();
  if (config_.grad_clip > 0) {
    // torch.nn.utils.clip_grad_norm_: coef = max_norm / (norm + 1e-6), clamped at 1.
    const at::Tensor coef = (config_.grad_clip / (total + 1e-6)).clamp_max(1.0);
#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 1)
    at::_foreach_mul_(grads, coef.to(grads.front().scalar_type()));
#else  // no tensor-scalar _foreach_mul_ before 2.1
    for (auto& g : grads) g.mul_(coef.to(g.scalar_type()));
#endif
  }
  return total;
}

void AdamW::Step(double lr) {
  at::NoGradGuard no_grad;
  ++steps_;
  const double bc1 = 1.0 - std::pow(config_.beta1, static_cast<double>(steps_));
  const double bc2 = 1.0 - std::pow(config_.beta2, static_cast<double>(steps_));
  const double step_size = lr / bc1, bc2_sqrt = std::sqrt(bc2);
  std::vector<at::Tensor> params, grads, exp_avg, exp_avg_sq;
  std::map<double, std::vector<at::Tensor>> decayed;  // weight decay -> its parameters
  for (auto& s : slots_) {
    if (!s.param.grad().defined()) continue;
    params.push_back(s.param);
    grads.push_back(s.param.grad());
    exp_avg.push_back(s.exp_avg);
    exp_avg_sq.push_back(s.exp_avg_sq);
    if (s.weight_decay != 0.0) decayed[s.weight_decay].push_back(s.param);
  }
  if (params.empty()) return;
  for (auto& [wd, ps] : decayed) at::_foreach_mul_(ps, 1.0 - lr * wd);
#if TORCH_VERSION_MAJOR >= 2
  at::_foreach_lerp_(exp_avg, grads, 1.0 - config_.beta1);
#else  // no _foreach_lerp_ before 2.0
  for (size_t i = 0; i < exp_avg.size(); ++i) exp_avg[i].lerp_(grads[i], 1.0 - config_.beta1);
#endif
  at::_foreach_mul_(exp_avg_sq, config_.beta2);
  at::_foreach_addcmul_(exp_avg_sq, grads, grads, 1.0 - config_.beta2);
  std::vector<at::Tensor> denom = at::_foreach_sqrt(exp_avg_sq);
  at::_foreach_div_(denom, bc2_sqrt);
  at::_foreach_add_(denom, config_.eps);
  at::_foreach_addcdiv_(params, exp_avg, denom, -step_size);
}

void AdamW::ZeroGrad() {
  for (auto& s : slots_)
    if (s.param.grad().defined()) s.param.mutable_grad() = at::Tensor();
}

io::TensorMap AdamW::StateTensors() const {
  io::TensorMap m;
  for (const auto& s : slots_) {
    m["exp_avg." + s.name] = s.exp_avg.detach().cpu();
    m["exp_avg_sq." + s.name] = s.exp_avg_sq.detach().cpu();
  }
  return m;
}

void AdamW::LoadState(const io::TensorMap& state, int64_t steps, const std::string& origin) {
  at::NoGradGuard no_grad;
  for (auto& s : slots_) {
    for (auto [key, dst] : {std::pair<std::string, at::Tensor*>{"exp_avg." + s.name, &s.exp_avg},
                            {"exp_avg_sq." + s.name, &s.exp_avg_sq}}) {
      auto it = state.find(key);
      ETHEAD_CHECK(it != state.end(), origin, ": optimiser state lacks '", key, "'");
      ETHEAD_CHECK(it->second.sizes() == dst->sizes(), origin, ": optimiser state '", key,
                   "' has shape ", it->second.sizes(), ", the parameter ", dst->sizes());
      dst->copy_(it->second);
    }
  }
  steps_ = steps;
}

}  // namespace ethead::train
