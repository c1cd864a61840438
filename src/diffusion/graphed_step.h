// One reverse-diffusion step of a denoiser, captured once as a CUDA graph and
// replayed for every step of every window (private to the diffusion component).
//
// The graph reads static buffers: the window's conditioning (copied in once per
// window), the prefix motion, x_t, the noise z, and the sampler's tables of
// timesteps and coefficients with a step counter on the device. One replay
// computes x̂₀ = net(prefix ‖ x_t, t), writes x_{t-1} = c_xt·x_t + c_x0·x̂₀ +
// c_noise·z back into x_t and advances the counter, so the host only launches
// the graph (and fills z where the step draws noise): a step costs one launch
// instead of a few hundred kernel launches.
#ifndef ETHEAD_SRC_DIFFUSION_GRAPHED_STEP_H_
#define ETHEAD_SRC_DIFFUSION_GRAPHED_STEP_H_

#include <torch/version.h>

#include <functional>
#include <memory>
#include <utility>
#include <vector>

#include "ethead/diffusion/denoiser.h"
#include "ethead/diffusion/schedule.h"

namespace ethead::diffusion::detail {

// `net` in bf16: a copy in which every floating-point parameter and buffer is
// rounded to bf16 (SampleOptions::bf16); `pairs` receives (net's tensor, the
// copy's) for every parameter and buffer, for refreshing the copy in place.
// Made without moving the global CPU random stream.
Denoiser Bf16Copy(const Denoiser& net, std::vector<std::pair<at::Tensor, at::Tensor>>* pairs);

// `c` in the floating-point type `dtype` (the padding mask stays bool).
DenoiserCondition CastCondition(const DenoiserCondition& c, at::ScalarType dtype);

// One denoiser call of a sampler in the network's own precision: `motion`
// (B, L, D) float32 is cast to the type of net's weights, `c` must already be
// in it (CastCondition), and x̂₀ comes back as float32. A bf16 network runs
// with autocast kept out, so its layer norms stay in bf16 (autocast would run
// them, and the residual stream after them, in fp32).
at::Tensor DenoiseInOwnPrecision(Denoiser& net, const at::Tensor& motion, const at::Tensor& steps,
                                 const DenoiserCondition& c);

// True when this build captures CUDA graphs (CUDA and LibTorch 2.x) and `t`
// is on a CUDA device.
bool CudaGraphsAvailable(const at::Tensor& t);

#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2
class GraphedStep {
 public:
  using NoiseFn = std::function<at::Tensor(at::IntArrayRef)>;
  // Captures `net`'s step (DenoiseInOwnPrecision: `net` may be a Bf16Copy)
  // for windows whose conditioning is shaped like `like` (net->Condition of
  // one window, in the network's precision).
  GraphedStep(Denoiser net, const DenoiserCondition& like);
  ~GraphedStep();
  GraphedStep(const GraphedStep&) = delete;
  GraphedStep& operator=(const GraphedStep&) = delete;

  // Uploads the sampler's timesteps and coefficients (only when they changed).
  void SetSteps(const std::vector<SamplerStep>& steps);
  // Runs the uploaded steps over one window; same contract as the eager loop.
  at::Tensor Run(const at::Tensor& prefix_motion, const DenoiserCondition& condition,
                 const at::Tensor& x_T, const std::vector<SamplerStep>& steps,
                 const NoiseFn& noise);

  // Run's parts, on the current stream: Load copies a window's conditioning,
  // prefix and x_T into the graph's buffers and resets the step counter;
  // Replay runs the next step (`z` its noise, undefined where the step draws
  // none); Result is a copy of x after the last replay.
  void Load(const at::Tensor& prefix_motion, const DenoiserCondition& condition,
            const at::Tensor& x_T);
  void Replay(const at::Tensor& z);
  at::Tensor Result() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One window of `first` and one of `second` at the same time, each graph on a
// stream of its own, both steps of a sampler step launched back to back: at
// batch 1 a denoiser step is a chain of small kernels, bound by their latency,
// so two independent chains share the GPU almost for free. The result equals
// first.Run(...) followed by second.Run(...), noise included: all of
// `first`'s draws are made before any of `second`'s (the one-at-a-time order).
struct GraphedWindow {
  GraphedStep* step = nullptr;
  at::Tensor prefix_motion, x_T;
  DenoiserCondition condition;
};
std::pair<at::Tensor, at::Tensor> RunConcurrently(const GraphedWindow& first,
                                                  const GraphedWindow& second,
                                                  const std::vector<SamplerStep>& steps,
                                                  const GraphedStep::NoiseFn& noise);
#endif

}  // namespace ethead::diffusion::detail

#endif  // ETHEAD_SRC_DIFFUSION_GRAPHED_STEP_H_
