#include "graphed_step.h"

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <ATen/autocast_mode.h>
#include <c10/core/InferenceMode.h>
#include <c10/core/impl/LocalDispatchKeySet.h>

#include <algorithm>

#include "ethead/core/error.h"
#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2
#include <ATen/cuda/CUDAEvent.h>
#include <ATen/cuda/CUDAGraph.h>
#include <c10/cuda/CUDAFunctions.h>
#include <c10/cuda/CUDAGuard.h>
#include <c10/cuda/CUDAStream.h>
#endif

namespace ethead::diffusion::detail {

Denoiser Bf16Copy(const Denoiser& net, std::vector<std::pair<at::Tensor, at::Tensor>>* pairs) {
  c10::InferenceMode normal_tensors(false);  // set_data needs them
  at::NoGradGuard no_grad;
  // clone() runs reset(), which draws initial weights from the global CPU
  // generator: put its state back, so a copy made in the middle of training
  // (a validation) leaves the training's random stream alone.
  at::Generator cpu = at::detail::getDefaultCPUGenerator();
  const at::Tensor cpu_state = cpu.get_state();
  auto copy = std::dynamic_pointer_cast<DenoiserImpl>(net->clone());
  cpu.set_state(cpu_state);
  for (const auto& list : {copy->parameters(), copy->buffers()}) {
    for (at::Tensor t : list) {
      if (t.is_floating_point()) t.set_data(t.to(at::kBFloat16));
    }
  }
  pairs->clear();
  const auto params = copy->named_parameters(), buffers = copy->named_buffers();
  for (const auto& p : net->named_parameters()) pairs->emplace_back(p.value(), params[p.key()]);
  for (const auto& p : net->named_buffers()) pairs->emplace_back(p.value(), buffers[p.key()]);
  return Denoiser(copy);
}

namespace {
// `f` applied to each tensor of `c`, undefined ones included.
template <typename F>
DenoiserCondition MapCondition(const DenoiserCondition& c, const F& f) {
  DenoiserCondition out;
  out.frame = f(c.frame);
  for (const auto& t : c.cross) out.cross.push_back(f(t));
  out.emotion_scale = f(c.emotion_scale);
  out.emotion_shift = f(c.emotion_shift);
  out.padding = f(c.padding);
  return out;
}
}  // namespace

DenoiserCondition CastCondition(const DenoiserCondition& c, at::ScalarType dtype) {
  return MapCondition(c, [&](const at::Tensor& t) {
    return t.defined() && t.is_floating_point() ? t.to(dtype) : t;
  });
}

at::Tensor DenoiseInOwnPrecision(Denoiser& net, const at::Tensor& motion, const at::Tensor& steps,
                                 const DenoiserCondition& c) {
  const at::ScalarType dtype = net->motion_proj->weight.scalar_type();
  if (dtype == motion.scalar_type()) return net->Denoise(motion, steps, c).to(at::kFloat);
  c10::impl::ExcludeDispatchKeyGuard no_autocast(c10::autocast_dispatch_keyset);
  return net->Denoise(motion.to(dtype), steps, c).to(at::kFloat);
}

#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2

bool CudaGraphsAvailable(const at::Tensor& t) { return t.defined() && t.is_cuda(); }

struct GraphedStep::Impl {
  Denoiser net{nullptr};  // what the graph runs (in its own precision)
  int64_t b = 0, tp = 0, tw = 0;
  DenoiserCondition cond;  // conditioning buffers of one window
  at::Tensor prefix, x, noise;
  at::Tensor index;                   // (1,) int64: the step being run
  at::Tensor t_table;                 // (T,) int64 timesteps
  at::Tensor coef_table;              // (T, 3) float: c_xt, c_x0, c_noise
  at::cuda::CUDAGraph graph;          // instantiated at capture_end
  std::vector<SamplerStep> uploaded;  // what the tables hold

  // The captured work: one step and the counter's advance.
  void Step() {
    const at::Tensor motion = at::cat({prefix, x}, 1);
    const at::Tensor steps = t_table.index_select(0, index).expand({b});
    const at::Tensor c = coef_table.index_select(0, index).reshape({3});
    const at::Tensor x0 = DenoiseInOwnPrecision(net, motion, steps, cond).narrow(1, tp, tw);
    x.copy_(x * c[0] + x0 * c[1] + noise * c[2]);
    index.add_(1);
  }
};

namespace {
DenoiserCondition Like(const DenoiserCondition& c) {
  return MapCondition(
      c, [](const at::Tensor& t) { return t.defined() ? at::zeros_like(t) : at::Tensor(); });
}

void CopyInto(at::Tensor& dst, const at::Tensor& src, const char* name) {
  ETHEAD_CHECK(dst.defined() == src.defined(), "graphed step: '", name,
               "' present at capture and absent now, or the reverse");
  if (dst.defined()) dst.copy_(src);
}

void CopyInto(DenoiserCondition& dst, const DenoiserCondition& src) {
  CopyInto(dst.frame, src.frame, "frame");
  ETHEAD_CHECK(dst.cross.size() == src.cross.size(), "graphed step: ", src.cross.size(),
               " cross-attention outputs for ", dst.cross.size());
  for (size_t i = 0; i < dst.cross.size(); ++i) CopyInto(dst.cross[i], src.cross[i], "cross");
  CopyInto(dst.emotion_scale, src.emotion_scale, "emotion_scale");
  CopyInto(dst.emotion_shift, src.emotion_shift, "emotion_shift");
  CopyInto(dst.padding, src.padding, "padding");
}

}  // namespace

GraphedStep::GraphedStep(Denoiser net, const DenoiserCondition& like) : impl_(new Impl) {
  Impl& g = *impl_;
  g.net = std::move(net);
  c10::InferenceMode inference;
  const auto& cfg = g.net->config;
  g.b = like.frame.size(0);
  g.tp = cfg.prefix;
  g.tw = cfg.window;
  const auto opts = like.frame.options().dtype(at::kFloat);
  g.cond = Like(like);
  g.prefix = at::zeros({g.b, g.tp, cfg.motion_dim}, opts);
  g.x = at::zeros({g.b, g.tw, cfg.motion_dim}, opts);
  g.noise = at::zeros({g.b, g.tw, cfg.motion_dim}, opts);
  g.index = at::zeros({1}, opts.dtype(at::kLong));
  g.t_table = at::ones({cfg.num_timesteps}, opts.dtype(at::kLong));
  g.coef_table = at::zeros({cfg.num_timesteps, 3}, opts);

  // Warm up on a side stream (cuBLAS handles and workspaces, kernel choice),
  // then capture there: the legacy default stream cannot be captured. With
  // autocast's cache off, a caller's autocast casts are captured rather than
  // read from tensors that die with its scope (a bf16 network needs none).
  c10::cuda::device_synchronize();  // set-up, once per capture
  const c10::cuda::CUDAStream stream = c10::cuda::getStreamFromPool();
  {
    c10::cuda::CUDAStreamGuard guard(stream);
    for (int i = 0; i < 3; ++i) g.Step();
    g.index.zero_();
    const bool cache = at::autocast::is_autocast_cache_enabled();
    at::autocast::set_autocast_cache_enabled(false);
    g.graph.capture_begin();
    g.Step();
    g.graph.capture_end();
    at::autocast::set_autocast_cache_enabled(cache);
  }
  c10::cuda::device_synchronize();
}

GraphedStep::~GraphedStep() = default;

void GraphedStep::SetSteps(const std::vector<SamplerStep>& steps) {
  c10::InferenceMode inference;
  Impl& g = *impl_;
  // A copy from pageable host memory waits for the stream: upload only when
  // the sampler changed, not once per window.
  auto same = [](const SamplerStep& a, const SamplerStep& b) {
    return a.t == b.t && a.c_xt == b.c_xt && a.c_x0 == b.c_x0 && a.c_noise == b.c_noise;
  };
  if (steps.size() == g.uploaded.size() &&
      std::equal(steps.begin(), steps.end(), g.uploaded.begin(), same))
    return;
  ETHEAD_CHECK(static_cast<int64_t>(steps.size()) <= g.t_table.size(0),
               "graphed step: ", steps.size(), " sampler steps for a schedule of ",
               g.t_table.size(0));
  std::vector<int64_t> t;
  std::vector<float> c;
  for (const auto& s : steps) {
    t.push_back(s.t);
    c.insert(c.end(), {static_cast<float>(s.c_xt), static_cast<float>(s.c_x0),
                       static_cast<float>(s.c_noise)});
  }
  const auto n = static_cast<int64_t>(steps.size());
  g.t_table.narrow(0, 0, n).copy_(at::tensor(t, at::kLong));
  g.coef_table.narrow(0, 0, n).copy_(at::tensor(c, at::kFloat).view({n, 3}));
  g.uploaded = steps;
}

void GraphedStep::Load(const at::Tensor& prefix_motion, const DenoiserCondition& condition,
                       const at::Tensor& x_T) {
  c10::InferenceMode inference;
  Impl& g = *impl_;
  CopyInto(g.cond, condition);
  g.prefix.copy_(prefix_motion);
  g.x.copy_(x_T);
  g.index.zero_();
}

void GraphedStep::Replay(const at::Tensor& z) {
  c10::InferenceMode inference;
  if (z.defined()) impl_->noise.copy_(z);
  impl_->graph.replay();
}

at::Tensor GraphedStep::Result() const {
  c10::InferenceMode inference;
  return impl_->x.clone();
}

at::Tensor GraphedStep::Run(const at::Tensor& prefix_motion, const DenoiserCondition& condition,
                            const at::Tensor& x_T, const std::vector<SamplerStep>& steps,
                            const NoiseFn& noise) {
  Load(prefix_motion, condition, x_T);
  for (const auto& s : steps) Replay(s.c_noise != 0 ? noise(x_T.sizes()) : at::Tensor());
  return Result();
}

std::pair<at::Tensor, at::Tensor> RunConcurrently(const GraphedWindow& first,
                                                  const GraphedWindow& second,
                                                  const std::vector<SamplerStep>& steps,
                                                  const GraphedStep::NoiseFn& noise) {
  const c10::cuda::CUDAStream current = c10::cuda::getCurrentCUDAStream();
  first.step->Load(first.prefix_motion, first.condition, first.x_T);
  second.step->Load(second.prefix_motion, second.condition, second.x_T);
  // `first`'s noise up front, on the current stream: its tensors stay alive
  // (and their memory unused by the current stream) until the join below.
  std::vector<at::Tensor> z1;
  z1.reserve(steps.size());
  for (const auto& s : steps)
    z1.push_back(s.c_noise != 0 ? noise(first.x_T.sizes()) : at::Tensor());
  const c10::cuda::CUDAStream a = c10::cuda::getStreamFromPool();
  c10::cuda::CUDAStream b = c10::cuda::getStreamFromPool();
  if (b == a) b = c10::cuda::getStreamFromPool();
  at::cuda::CUDAEvent ready;
  ready.record(current);
  ready.block(a);
  ready.block(b);
  for (size_t i = 0; i < steps.size(); ++i) {
    {
      c10::cuda::CUDAStreamGuard on_a(a);
      first.step->Replay(z1[i]);
    }
    c10::cuda::CUDAStreamGuard on_b(b);  // `second`'s draws come after all of `first`'s
    second.step->Replay(steps[i].c_noise != 0 ? noise(second.x_T.sizes()) : at::Tensor());
  }
  at::cuda::CUDAEvent done_a, done_b;
  done_a.record(a);
  done_b.record(b);
  done_a.block(current);
  done_b.block(current);
  return {first.step->Result(), second.step->Result()};
}

#else

bool CudaGraphsAvailable(const at::Tensor&) { return false; }

#endif

}  // namespace ethead::diffusion::detail
