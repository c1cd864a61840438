#include "ethead/train/optimizer.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <cmath>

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

at::Tensor AdamW::ClipGradients() {
  at::NoGradGuard no_grad;
  std::vector<at::Tensor> norms;
  for (auto& s : slots_)
    if (s.param.grad().defined()) norms.push_back(s.param.grad().detach().norm().to(at::kDouble));
  if (norms.empty()) return at::zeros({}, slots_.front().param.options().dtype(at::kDouble));
  at::Tensor total = at::stack(norms).norm();
  if (config_.grad_clip > 0) {
    // torch.nn.utils.clip_grad_norm_: coef = max_norm / (norm + 1e-6), clamped at 1.
    const at::Tensor coef = (config_.grad_clip / (total + 1e-6)).clamp_max(1.0);
    for (auto& s : slots_)
      if (s.param.grad().defined()) s.param.mutable_grad().mul_(coef.to(s.param.scalar_type()));
  }
  return total;
}

void AdamW::Step(double lr) {
  at::NoGradGuard no_grad;
  ++steps_;
  const double bc1 = 1.0 - std::pow(config_.beta1, static_cast<double>(steps_));
  const double bc2 = 1.0 - std::pow(config_.beta2, static_cast<double>(steps_));
  const double step_size = lr / bc1, bc2_sqrt = std::sqrt(bc2);
  for (auto& s : slots_) {
    const at::Tensor& g = s.param.grad();
    if (!g.defined()) continue;
    if (s.weight_decay != 0.0) s.param.mul_(1.0 - lr * s.weight_decay);
    s.exp_avg.lerp_(g, 1.0 - config_.beta1);
    s.exp_avg_sq.mul_(config_.beta2).addcmul_(g, g, 1.0 - config_.beta2);
    const at::Tensor denom = (s.exp_avg_sq.sqrt() / bc2_sqrt).add_(config_.eps);
    s.param.addcdiv_(s.exp_avg, denom, -step_size);
  }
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
