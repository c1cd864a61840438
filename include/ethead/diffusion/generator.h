// The cascade of the two diffusion generators and their sliding-window
// sampling (paper, "Formulation" and "Architecture"; DiffPoseTalk's windows).
// The face generator predicts expression and jaw; the head generator predicts
// the neck rotation (6D) conditioned on the face generator's output for the
// same window. An utterance of N frames is cut into ⌈N / T_w⌉ windows of T_w
// frames; each window is conditioned on the last T_p frames generated before
// it (a learned start prefix for the first). Motion here is in the
// network's normalised space; the pipeline converts it to FLAME parameters.
#ifndef ETHEAD_DIFFUSION_GENERATOR_H_
#define ETHEAD_DIFFUSION_GENERATOR_H_

#include <functional>

#include "ethead/diffusion/denoiser.h"
#include "ethead/diffusion/schedule.h"

namespace ethead::diffusion {

// Speech features of a batch of utterances at the motion frame rate, padded
// to a common length N.
struct SpeechFeatures {
  at::Tensor content;      // (B, N, content_dim)
  at::Tensor emotion;      // (B, N, emotion_dim)
  at::Tensor enhancement;  // (B, N, enhancement_dim) or undefined
  at::Tensor shape;        // (B, shape_dim)
  at::Tensor lengths;      // (B,) int64 frames of each utterance (<= N), CPU; undefined = all N
};

struct GeneratedMotion {
  at::Tensor face;  // (B, N, face motion_dim)
  at::Tensor head;  // (B, N, head motion_dim)
};

// Features of frames [start - prefix, start + window) of `x` (B, N, C):
// frames before 0 come from `start_prefix` (B, prefix, C) and frames past N
// repeat frame N - 1. Returns (B, prefix + window, C).
at::Tensor WindowSlice(const at::Tensor& x, int64_t start, int64_t prefix, int64_t window,
                       const at::Tensor& start_prefix);

class TalkingHeadGeneratorImpl : public torch::nn::Cloneable<TalkingHeadGeneratorImpl> {
 public:
  TalkingHeadGeneratorImpl(DenoiserConfig face, DenoiserConfig head, ScheduleConfig schedule);
  void reset() override;

  // Samples both generators over every window of the batch. `seed` makes the
  // noise repeatable on a device type (it seeds a private copy of the device's
  // generator); as in DiffPoseTalk one initial noise is reused for every window.
  // With `row_seeds` (one per row), row b's initial noise comes from its own
  // seed, so a deterministic sampler (DDIM, η = 0) gives every utterance the
  // same result whatever else shares its batch; the per-step noise of DDPM
  // still comes from `seed`.
  GeneratedMotion Sample(const SpeechFeatures& speech, const SamplerConfig& sampler, uint64_t seed,
                         const std::vector<uint64_t>& row_seeds = {});

  DenoiserConfig face_config, head_config;
  ScheduleConfig schedule_config;
  Denoiser face{nullptr}, head{nullptr};
  NoiseSchedule schedule;

 private:
  using NoiseFn = std::function<at::Tensor(at::IntArrayRef)>;
  // One reverse process of `net` over one window: x_T (B, T_w, D) to the
  // clean window (B, T_w, D), conditioned on `prefix_motion` (B, T_p, D) and
  // the rest of `base`.
  at::Tensor SampleWindow(Denoiser& net, const std::vector<SamplerStep>& steps,
                          const at::Tensor& prefix_motion, const DenoiserInputs& base,
                          const at::Tensor& x_T, const NoiseFn& noise);
};
TORCH_MODULE(TalkingHeadGenerator);

}  // namespace ethead::diffusion

#endif  // ETHEAD_DIFFUSION_GENERATOR_H_
