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

// A copy of `net` whose linear layers (and the attention's fused input
// projections) hold bf16 weights; `pairs` receives (net's tensor, the copy's)
// for every parameter and buffer, for refreshing the copy. Under bf16
// autocast the copy multiplies with the weights autocast would use (its cast
// is the same rounding: Denoiser.Bf16CopyRoundsOnlyTheLinearWeights), without
// a cast kernel per weight per step: a captured graph cannot use autocast's
// weight cache, which is freed with its scope.
Denoiser Bf16Copy(const Denoiser& net, std::vector<std::pair<at::Tensor, at::Tensor>>* pairs);

// True when this build captures CUDA graphs (CUDA and LibTorch 2.x) and `t`
// is on a CUDA device.
bool CudaGraphsAvailable(const at::Tensor& t);

#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2
class GraphedStep {
 public:
  using NoiseFn = std::function<at::Tensor(at::IntArrayRef)>;
  // Captures `net`'s step for windows whose conditioning is shaped like `like`
  // (net->Condition of one window), under the autocast state in effect.
  GraphedStep(Denoiser net, const DenoiserCondition& like);
  ~GraphedStep();
  GraphedStep(const GraphedStep&) = delete;
  GraphedStep& operator=(const GraphedStep&) = delete;

  // Under bf16 autocast the graph runs a bf16 copy of the network
  // (Bf16Copy): Refresh copies the network's current weights into it, for
  // weights changed in place since the capture (an optimizer's step).
  void Refresh();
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
