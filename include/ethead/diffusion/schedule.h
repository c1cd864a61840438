// The diffusion noise schedule and the reverse-process samplers of the
// talking-head generators (paper, "Formulation"; DiffPoseTalk's conventions):
// a cosine schedule (Nichol & Dhariwal, s = 0.008, betas clipped to
// [1e-4, 0.999]) of T steps, indexed 1..T with a padded step 0 (β₀ = 0,
// ᾱ₀ = 1); the network predicts the clean sample x̂₀; sampling is DDPM's
// ancestral sampler over all T steps, or DDIM over any number of steps.
//
// Coefficients live on the host (doubles) and as device tensors; a sampler
// step is pure tensor arithmetic with host scalars, so the loop never reads
// device memory back.
#ifndef ETHEAD_DIFFUSION_SCHEDULE_H_
#define ETHEAD_DIFFUSION_SCHEDULE_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

namespace ethead::diffusion {

struct ScheduleConfig {
  int64_t num_timesteps = 500;
  std::string kind = "cosine";  // "cosine" or "linear" (beta_1 .. beta_T)
  double cosine_s = 0.008;
  double beta_1 = 1e-4, beta_T = 0.02;  // linear schedule only
  template <typename V>
  void Fields(V& v) {
    v("num_timesteps", num_timesteps);
    v("kind", kind);
    v("cosine_s", cosine_s);
    v("beta_1", beta_1);
    v("beta_T", beta_T);
  }
  void Validate() const;
};

class NoiseSchedule {
 public:
  explicit NoiseSchedule(const ScheduleConfig& config = {});

  int64_t num_timesteps() const { return config_.num_timesteps; }
  const ScheduleConfig& config() const { return config_; }
  // Index 0..T (0 is the padded clean step).
  double beta(int64_t t) const { return betas_[t]; }
  double alpha(int64_t t) const { return 1.0 - betas_[t]; }
  double alpha_bar(int64_t t) const { return alpha_bars_[t]; }
  // Standard deviation of q(x_{t-1} | x_t, x_0): sqrt(β̃_t).
  double posterior_std(int64_t t) const { return posterior_std_[t]; }

  // (T + 1,) float64 tensors of β and ᾱ, for tests and device-side indexing.
  at::Tensor betas() const;
  at::Tensor alpha_bars() const;

  // q(x_t | x_0): √ᾱ_t x₀ + √(1 − ᾱ_t) ε. x0 and noise (B, ...); t (B,) int64
  // on x0's device, in [0, T]. Gathers ᾱ on the device (no host sync).
  at::Tensor AddNoise(const at::Tensor& x0, const at::Tensor& noise, const at::Tensor& t) const;

  // Uniform training steps in [1, T]: (batch,) int64 on `device`.
  at::Tensor SampleTimesteps(int64_t batch, const at::Device& device) const;

 private:
  ScheduleConfig config_;
  std::vector<double> betas_, alpha_bars_, posterior_std_;
  // (T + 1, 2) [√ᾱ, √(1−ᾱ)] on the device last used, float32. Not thread-safe
  // across devices; one schedule per model.
  mutable at::Tensor noise_coefs_device_;
};

// One reverse step of a sampler that works from the network's x̂₀.
struct SamplerStep {
  int64_t t = 0;       // the step the network is evaluated at
  int64_t t_prev = 0;  // the step the update lands on (0 at the end)
  // x_prev = c_xt · x_t + c_x0 · x̂₀ + c_noise · z
  double c_xt = 0, c_x0 = 0, c_noise = 0;
};

struct SamplerConfig {
  std::string kind = "ddpm";   // "ddpm" (all T steps, the paper) or "ddim"
  int64_t sampling_steps = 0;  // network evaluations of DDIM; 0 = all T timesteps
  double eta = 0.0;            // DDIM stochasticity (0 = deterministic)
  // Window borders (generator.cc): each window after the first is moved over
  // its first `border_blend` frames, fully at the first and linearly less,
  // by how far the network's own estimate of the last prefix frame is from
  // that frame. 0 = off, the paper's sampler; the default 4 brings the jumps at
  // the borders to the data's own (docs/talking-head.md, "Window borders").
  int64_t border_blend = 4;
  template <typename V>
  void Fields(V& v) {
    v("kind", kind);
    v("sampling_steps", sampling_steps);
    v("eta", eta);
    v("border_blend", border_blend);
  }
  void Validate() const;
};

// The steps of a sampler, from t = T down to the last one that lands on 0.
// DDPM: x_{t-1} = (1−ᾱ_{t−1})√α_t/(1−ᾱ_t) · x_t + (1−α_t)√ᾱ_{t−1}/(1−ᾱ_t) · x̂₀ + σ_t z,
// σ_t = √β̃_t, z = 0 at t = 1 (DiffPoseTalk's "sample" target, flexibility 0).
// DDIM (Song et al. 2021) on the evenly spaced steps round(T − k·T/N), k = 0..N−1:
// ε̂ = (x_t − √ᾱ_t x̂₀)/√(1−ᾱ_t); x_prev = √ᾱ_prev x̂₀ + √(1−ᾱ_prev−σ²) ε̂ + σ z,
// σ = η √((1−ᾱ_prev)/(1−ᾱ_t)) √(1−ᾱ_t/ᾱ_prev).
std::vector<SamplerStep> MakeSamplerSteps(const NoiseSchedule& schedule,
                                          const SamplerConfig& config);

// Applies one step: x_t, x0_hat and noise of equal shape.
at::Tensor ApplyStep(const SamplerStep& step, const at::Tensor& x_t, const at::Tensor& x0_hat,
                     const at::Tensor& noise);

}  // namespace ethead::diffusion

#endif  // ETHEAD_DIFFUSION_SCHEDULE_H_
