#include "ethead/diffusion/schedule.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>

#include "ethead/core/error.h"

namespace ethead::diffusion {

void ScheduleConfig::Validate() const {
  ETHEAD_CHECK(num_timesteps >= 1, "config key 'num_timesteps' must be >= 1, got ", num_timesteps);
  ETHEAD_CHECK(kind == "cosine" || kind == "linear",
               "config key 'kind' must be cosine or linear, got '", kind, "'");
  ETHEAD_CHECK(cosine_s > 0, "config key 'cosine_s' must be positive, got ", cosine_s);
  ETHEAD_CHECK(beta_1 > 0 && beta_T < 1 && beta_1 <= beta_T,
               "config keys 'beta_1', 'beta_T' must satisfy 0 < beta_1 <= beta_T < 1, got ", beta_1,
               ", ", beta_T);
}

void SamplerConfig::Validate() const {
  ETHEAD_CHECK(kind == "ddpm" || kind == "ddim", "config key 'kind' must be ddpm or ddim, got '",
               kind, "'");
  ETHEAD_CHECK(sampling_steps >= 0, "config key 'sampling_steps' must be >= 0, got ",
               sampling_steps);
  ETHEAD_CHECK(eta >= 0 && eta <= 1, "config key 'eta' must be in [0, 1], got ", eta);
  ETHEAD_CHECK(border_blend >= 0, "config key 'border_blend' must be >= 0, got ", border_blend);
}

NoiseSchedule::NoiseSchedule(const ScheduleConfig& config) : config_(config) {
  config_.Validate();
  const int64_t T = config_.num_timesteps;
  betas_.assign(T + 1, 0.0);
  if (config_.kind == "cosine") {
    const double s = config_.cosine_s;
    auto f = [&](double t) {
      const double c = std::cos((t / T + s) / (1 + s) * M_PI * 0.5);
      return c * c;
    };
    const double f0 = f(0);
    for (int64_t t = 1; t <= T; ++t) {
      const double ab = f(t) / f0, ab_prev = f(t - 1) / f0;
      betas_[t] = std::clamp(1.0 - ab / ab_prev, 1e-4, 0.999);
    }
  } else {
    for (int64_t t = 1; t <= T; ++t)
      betas_[t] = T == 1 ? config_.beta_1
                         : config_.beta_1 + (config_.beta_T - config_.beta_1) * (t - 1) / (T - 1);
  }
  alpha_bars_.assign(T + 1, 1.0);
  double log_sum = 0;
  for (int64_t t = 1; t <= T; ++t) {
    log_sum += std::log(1.0 - betas_[t]);
    alpha_bars_[t] = std::exp(log_sum);
  }
  posterior_std_.assign(T + 1, 0.0);
  for (int64_t t = 1; t <= T; ++t)
    posterior_std_[t] = std::sqrt((1 - alpha_bars_[t - 1]) / (1 - alpha_bars_[t]) * betas_[t]);
}

at::Tensor NoiseSchedule::betas() const { return at::tensor(betas_, at::kDouble); }

at::Tensor NoiseSchedule::alpha_bars() const { return at::tensor(alpha_bars_, at::kDouble); }

at::Tensor NoiseSchedule::AddNoise(const at::Tensor& x0, const at::Tensor& noise,
                                   const at::Tensor& t) const {
  ETHEAD_CHECK(x0.sizes() == noise.sizes(), "AddNoise: x0 ", x0.sizes(), " and noise ",
               noise.sizes(), " differ");
  ETHEAD_CHECK(t.dim() == 1 && t.size(0) == x0.size(0),
               "AddNoise: t must be (B,) with B = ", x0.size(0), ", got ", t.sizes());
  // √ᾱ and √(1−ᾱ) come from double precision: in float32, 1 − ᾱ near t = 1
  // (ᾱ ≈ 0.9999) would keep only a few significant digits.
  if (!noise_coefs_device_.defined() || noise_coefs_device_.device() != x0.device()) {
    at::Tensor ab = alpha_bars();
    noise_coefs_device_ = at::stack({ab.sqrt(), (1 - ab).sqrt()}, 1).to(x0.device(), at::kFloat);
  }
  std::vector<int64_t> shape(x0.dim(), 1);
  shape[0] = x0.size(0);
  at::Tensor c = noise_coefs_device_.index_select(0, t).to(x0.scalar_type());  // (B, 2)
  return c.select(1, 0).view(shape) * x0 + c.select(1, 1).view(shape) * noise;
}

at::Tensor NoiseSchedule::SampleTimesteps(int64_t batch, const at::Device& device) const {
  return at::randint(1, config_.num_timesteps + 1, {batch},
                     at::TensorOptions().dtype(at::kLong).device(device));
}

std::vector<SamplerStep> MakeSamplerSteps(const NoiseSchedule& schedule,
                                          const SamplerConfig& config) {
  config.Validate();
  const int64_t T = schedule.num_timesteps();
  std::vector<SamplerStep> steps;
  if (config.kind == "ddpm") {
    ETHEAD_CHECK(config.sampling_steps == 0 || config.sampling_steps == T,
                 "the DDPM sampler runs all ", T,
                 " steps; for fewer use ddim (got steps = ", config.sampling_steps, ")");
    for (int64_t t = T; t >= 1; --t) {
      SamplerStep s;
      s.t = t;
      s.t_prev = t - 1;
      const double a = schedule.alpha(t), ab = schedule.alpha_bar(t),
                   ab_prev = schedule.alpha_bar(t - 1);
      s.c_xt = (1 - ab_prev) * std::sqrt(a) / (1 - ab);
      s.c_x0 = (1 - a) * std::sqrt(ab_prev) / (1 - ab);
      s.c_noise = t > 1 ? schedule.posterior_std(t) : 0.0;
      steps.push_back(s);
    }
    return steps;
  }
  const int64_t n = config.sampling_steps == 0 ? T : config.sampling_steps;
  ETHEAD_CHECK(n >= 1 && n <= T, "DDIM steps must be in [1, ", T, "], got ", n);
  std::vector<int64_t> ts;
  for (int64_t k = 0; k < n; ++k)
    ts.push_back(static_cast<int64_t>(std::llround(T - k * static_cast<double>(T) / n)));
  for (size_t i = 0; i < ts.size(); ++i) {
    SamplerStep s;
    s.t = ts[i];
    s.t_prev = i + 1 < ts.size() ? ts[i + 1] : 0;
    const double ab = schedule.alpha_bar(s.t), ab_prev = schedule.alpha_bar(s.t_prev);
    const double sigma =
        config.eta * std::sqrt((1 - ab_prev) / (1 - ab)) * std::sqrt(1 - ab / ab_prev);
    const double dir = std::sqrt(std::max(0.0, 1 - ab_prev - sigma * sigma));
    // x_prev = √ᾱ_prev x̂₀ + dir · (x_t − √ᾱ_t x̂₀)/√(1−ᾱ_t) + σ z
    s.c_xt = dir / std::sqrt(1 - ab);
    s.c_x0 = std::sqrt(ab_prev) - dir * std::sqrt(ab) / std::sqrt(1 - ab);
    s.c_noise = s.t_prev > 0 ? sigma : 0.0;
    steps.push_back(s);
  }
  return steps;
}

at::Tensor ApplyStep(const SamplerStep& step, const at::Tensor& x_t, const at::Tensor& x0_hat,
                     const at::Tensor& noise) {
  at::Tensor out = x_t * step.c_xt + x0_hat * step.c_x0;
  if (step.c_noise != 0) out = out + noise * step.c_noise;
  return out;
}

}  // namespace ethead::diffusion
