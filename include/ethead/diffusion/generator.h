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
#include <memory>
#include <utility>
#include <vector>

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

// How Sample runs the denoiser: settings that change speed, not the model
// (the pipeline's InferenceOptions::execution; JSON keys as named).
struct ExecutionOptions {
  // On CUDA (LibTorch 2.x builds), replay each denoiser step as a captured
  // CUDA graph: one launch per step instead of a few hundred kernels. The
  // graphs are kept per batch size and re-captured when the parameters move.
  bool cuda_graphs = true;
  // With graphs, run head window w and face window w + 1 at the same time on
  // two streams (the same result; faster where a step is latency-bound).
  bool overlap_windows = true;
  // Run the denoising steps on bf16 copies of the denoisers (every weight,
  // layer norms and residual stream in bf16; no autocast), made once and
  // refreshed when the weights change. The window conditioning is computed
  // in fp32 and rounded; the sampler's state x_t and its update stay fp32.
  // Meant for CUDA; it runs on the CPU too.
  bool bf16 = false;
  // Draw every noise tensor with the CPU generator and copy it to the device:
  // a seed then gives the same noise on the CPU and on CUDA (for comparing
  // devices; each draw costs a host-to-device copy).
  bool host_noise = false;
  template <typename V>
  void Fields(V& v) {
    v("cuda_graphs", cuda_graphs);
    v("overlap_windows", overlap_windows);
    v("bf16", bf16);
    v("host_noise", host_noise);
  }
};

// How one Sample call draws its noise, and runs.
struct SampleOptions : ExecutionOptions {
  // Seeds a private copy of the device's generator (the global one is left
  // alone); as in DiffPoseTalk, one initial noise is reused for every window.
  uint64_t seed = 0;
  // With one seed per row, row b's initial noise comes from its own seed, so a
  // deterministic sampler (DDIM, η = 0) gives every utterance the same result
  // whatever else shares its batch; DDPM's per-step noise still comes from `seed`.
  std::vector<uint64_t> row_seeds;
};

class TalkingHeadGeneratorImpl : public torch::nn::Cloneable<TalkingHeadGeneratorImpl> {
 public:
  TalkingHeadGeneratorImpl(DenoiserConfig face, DenoiserConfig head, ScheduleConfig schedule);
  void reset() override;

  // Samples both generators over every window of the batch (no autograd:
  // call it under InferenceMode or NoGradGuard). The sampling loop reads
  // nothing back from the device.
  GeneratedMotion Sample(const SpeechFeatures& speech, const SamplerConfig& sampler,
                         const SampleOptions& options);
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
  // the window's `condition` (Condition of its inputs, in net's precision).
  at::Tensor SampleWindow(Denoiser& net, const std::vector<SamplerStep>& sampler_steps,
                          const at::Tensor& prefix_motion, const DenoiserCondition& condition,
                          const at::Tensor& x_T, const NoiseFn& noise);
  // The same through a captured CUDA graph of `net`'s step (`which`: 0 face, 1 head).
  at::Tensor SampleWindowGraphed(int which, Denoiser& net,
                                 const std::vector<SamplerStep>& sampler_steps,
                                 const at::Tensor& prefix_motion,
                                 const DenoiserCondition& condition, const at::Tensor& x_T,
                                 const NoiseFn& noise);

  // Head window w and face window w + 1 through their graphs at once, on two
  // streams; returns (head, face), equal to running them one after the other.
  // The nets are the denoisers or their bf16 copies.
  std::pair<at::Tensor, at::Tensor> SampleHeadAndNextFaceGraphed(
      const std::vector<SamplerStep>& sampler_steps, Denoiser& head_net,
      const at::Tensor& head_prefix, const DenoiserCondition& head_c, const at::Tensor& head_T,
      Denoiser& face_net, const at::Tensor& face_prefix, const DenoiserCondition& face_c,
      const at::Tensor& face_T, const NoiseFn& noise);

  friend class WindowStream;
  struct Stepper;     // one window after the other (generator.cc): Sample and WindowStream
  struct GraphCache;  // CUDA graphs of the denoiser steps (generator.cc)
  std::shared_ptr<GraphCache> graphs_;
  struct Bf16Copies;  // bf16 copies of the denoisers (SampleOptions::bf16)
  std::shared_ptr<Bf16Copies> bf16_;
};
TORCH_MODULE(TalkingHeadGenerator);

// The sliding-window sampling of TalkingHeadGenerator::Sample one window at a
// time, for speech that arrives over time (the streaming pipeline). Window w
// runs the same step as Sample's window w: the same prefix (the last T_p
// frames of window w − 1, the learned start for w = 0), the same noise (one
// initial x_T per generator drawn at construction, then the per-step noise of
// face w and head w from one generator, in Sample's order), the same border
// blend and padding mask. So the windows of a stream equal Sample's on the
// whole utterance (batch `batch`, the same SampleOptions) bit for bit on one
// device; Sample with graphs and overlap_windows runs face w + 1 beside head
// w, which a stream cannot (face w + 1's speech has not arrived).
// Call under InferenceMode or NoGradGuard, the generator in eval mode.
class WindowStream {
 public:
  WindowStream(TalkingHeadGenerator generator, const SamplerConfig& sampler,
               const SampleOptions& options, int64_t batch, const c10::Device& device);
  ~WindowStream();
  WindowStream(const WindowStream&) = delete;
  WindowStream& operator=(const WindowStream&) = delete;

  // Samples window w = windows(). `speech` holds its frames on the device:
  // for w = 0, frames [0, k); for w > 0, the T_p frames before the window and
  // then its own, [w·T_w − T_p, w·T_w + k), with 1 <= k <= T_w (k < T_w only
  // for the utterance's last window, whose missing frames are padding as in
  // Sample). lengths must be undefined. Returns face (B, k, D_face), head
  // (B, k, D_head) in the network's normalised space.
  GeneratedMotion Next(const SpeechFeatures& speech);
  int64_t windows() const;  // windows sampled so far

 private:
  TalkingHeadGenerator generator_;
  std::unique_ptr<TalkingHeadGeneratorImpl::Stepper> stepper_;
};

}  // namespace ethead::diffusion

#endif  // ETHEAD_DIFFUSION_GENERATOR_H_
