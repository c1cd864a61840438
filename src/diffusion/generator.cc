#include "ethead/diffusion/generator.h"

#include <ATen/ATen.h>
#include <ATen/autocast_mode.h>

#include <algorithm>
#include <map>
#include <tuple>

#include "ethead/core/error.h"
#include "graphed_step.h"

namespace ethead::diffusion {

at::Tensor WindowSlice(const at::Tensor& x, int64_t start, int64_t prefix, int64_t window,
                       const at::Tensor& start_prefix) {
  const int64_t n = x.size(1);
  ETHEAD_CHECK(n > 0, "WindowSlice: empty sequence");
  std::vector<at::Tensor> parts;
  const int64_t from = start - prefix;
  if (from < 0) {
    ETHEAD_CHECK(start_prefix.defined() && start_prefix.size(1) == prefix,
                 "WindowSlice: a first window needs a start prefix of ", prefix, " frames");
    parts.push_back(start_prefix.narrow(1, prefix + from, -from));
  }
  const int64_t a = std::max<int64_t>(from, 0), b = std::min(start + window, n);
  if (b > a) parts.push_back(x.narrow(1, a, b - a));
  const int64_t missing = start + window - std::max(b, a);
  if (missing > 0) parts.push_back(x.narrow(1, n - 1, 1).expand({-1, missing, -1}));
  return at::cat(parts, 1);
}

namespace {

// Where a network's parameters and buffers live, and their version counters.
struct WeightState {
  std::vector<const void*> where;
  std::vector<int64_t> versions;
};

WeightState StateOf(const Denoiser& net) {
  WeightState s;
  for (const auto& list : {net->parameters(), net->buffers()}) {
    for (const auto& t : list) {
      s.where.push_back(t.data_ptr());
      s.versions.push_back(t.is_inference() ? 0 : t._version());  // inference tensors keep none
    }
  }
  return s;
}

}  // namespace

// The bf16 copies of the two denoisers (SampleOptions::bf16), made on first
// use. Moved or replaced weights make a copy anew; weights changed in place
// (their version counters moved: an optimizer's step) are copied into it, so
// its own tensors stay where a captured graph reads them.
struct TalkingHeadGeneratorImpl::Bf16Copies {
  struct Entry {
    WeightState source;
    Denoiser net{nullptr};
    std::vector<std::pair<at::Tensor, at::Tensor>> pairs;  // (source tensor, copy's)
  };
  Entry entries[2];  // face, head

  Denoiser Get(int which, const Denoiser& source) {
    Entry& e = entries[which];
    WeightState now = StateOf(source);
    if (!e.net || e.source.where != now.where) {
      e.net = detail::Bf16Copy(source, &e.pairs);
    } else if (e.source.versions != now.versions) {
      c10::InferenceMode inference;
      for (auto& [from, to] : e.pairs) to.copy_(from);
    }
    e.source = std::move(now);
    return e.net;
  }
};

// Captured denoiser steps, keyed by (generator, batch, padding mask or none, the
// network's precision, autocast, device), each with the weight addresses it
// was captured with: a graph reads its weights where they were, so moved or
// replaced weights make it stale and it is captured again (weights changed in
// place are read as they are).
struct TalkingHeadGeneratorImpl::GraphCache {
#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2
  using Key = std::tuple<int, int64_t, bool, at::ScalarType, bool, int>;
  struct Entry {
    std::vector<const void*> weights;
    std::unique_ptr<detail::GraphedStep> step;
  };
  std::map<Key, Entry> entries;

  // `net`'s graph (`which`: 0 face, 1 head) for windows conditioned like `c`,
  // captured on first use or when stale, with `sampler_steps` uploaded.
  detail::GraphedStep& Get(int which, Denoiser& net, const DenoiserCondition& c,
                           const at::Tensor& x_T, const std::vector<SamplerStep>& sampler_steps) {
    const Key key{which,
                  x_T.size(0),
                  c.padding.defined(),
                  net->motion_proj->weight.scalar_type(),
                  at::autocast::is_autocast_enabled(at::kCUDA),
                  x_T.device().index()};
    std::vector<const void*> weights = StateOf(net).where;
    auto& e = entries[key];
    if (!e.step || e.weights != weights) {
      e.step.reset();  // free the stale graph's memory before capturing anew
      e.step = std::make_unique<detail::GraphedStep>(net, c);
      e.weights = std::move(weights);
    }
    e.step->SetSteps(sampler_steps);
    return *e.step;
  }
#endif
};

TalkingHeadGeneratorImpl::TalkingHeadGeneratorImpl(DenoiserConfig f, DenoiserConfig h,
                                                   ScheduleConfig s)
    : face_config(std::move(f)),
      head_config(std::move(h)),
      schedule_config(std::move(s)),
      schedule(schedule_config) {
  reset();
}

void TalkingHeadGeneratorImpl::reset() {
  ETHEAD_CHECK(face_config.window == head_config.window && face_config.prefix == head_config.prefix,
               "generator: face and head windows differ (", face_config.window, "+",
               face_config.prefix, " vs ", head_config.window, "+", head_config.prefix, ")");
  ETHEAD_CHECK(face_config.window >= face_config.prefix, "generator: window ", face_config.window,
               " shorter than its prefix ", face_config.prefix);
  ETHEAD_CHECK(head_config.cond_motion_dim == face_config.motion_dim,
               "generator: the head generator's cond_motion_dim (", head_config.cond_motion_dim,
               ") must equal the face motion_dim (", face_config.motion_dim, ")");
  ETHEAD_CHECK(face_config.num_timesteps == schedule_config.num_timesteps &&
                   head_config.num_timesteps == schedule_config.num_timesteps,
               "generator: denoisers and schedule disagree on the number of sampler_steps");
  schedule = NoiseSchedule(schedule_config);
  face = register_module("face", Denoiser(face_config));
  head = register_module("head", Denoiser(head_config));
  graphs_ = std::make_shared<GraphCache>();  // a clone captures its own
  bf16_ = std::make_shared<Bf16Copies>();
}

at::Tensor TalkingHeadGeneratorImpl::SampleWindow(Denoiser& net,
                                                  const std::vector<SamplerStep>& sampler_steps,
                                                  const at::Tensor& prefix_motion,
                                                  const DenoiserCondition& c, const at::Tensor& x_T,
                                                  const NoiseFn& noise) {
  const int64_t b = x_T.size(0), tp = net->config.prefix, tw = net->config.window;
  at::Tensor x = x_T;
  for (const auto& s : sampler_steps) {
    const at::Tensor motion = at::cat({prefix_motion, x}, 1);
    const at::Tensor t = at::full({b}, s.t, x.options().dtype(at::kLong));
    at::Tensor x0 = detail::DenoiseInOwnPrecision(net, motion, t, c).narrow(1, tp, tw);
    x = ApplyStep(s, x, x0, s.c_noise != 0 ? noise(x.sizes()) : at::Tensor());
  }
  return x;
}

at::Tensor TalkingHeadGeneratorImpl::SampleWindowGraphed(
    int which, Denoiser& net, const std::vector<SamplerStep>& sampler_steps,
    const at::Tensor& prefix_motion, const DenoiserCondition& condition, const at::Tensor& x_T,
    const NoiseFn& noise) {
#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2
  return graphs_->Get(which, net, condition, x_T, sampler_steps)
      .Run(prefix_motion, condition, x_T, sampler_steps, noise);
#else
  (void)which;
  return SampleWindow(net, sampler_steps, prefix_motion, condition, x_T, noise);
#endif
}

std::pair<at::Tensor, at::Tensor> TalkingHeadGeneratorImpl::SampleHeadAndNextFaceGraphed(
    const std::vector<SamplerStep>& sampler_steps, Denoiser& head_net,
    const at::Tensor& head_prefix, const DenoiserCondition& head_c, const at::Tensor& head_T,
    Denoiser& face_net, const at::Tensor& face_prefix, const DenoiserCondition& face_c,
    const at::Tensor& face_T, const NoiseFn& noise) {
#if defined(ETHEAD_WITH_CUDA) && TORCH_VERSION_MAJOR >= 2
  detail::GraphedWindow h{&graphs_->Get(1, head_net, head_c, head_T, sampler_steps), head_prefix,
                          head_T, head_c};
  detail::GraphedWindow f{&graphs_->Get(0, face_net, face_c, face_T, sampler_steps), face_prefix,
                          face_T, face_c};
  return detail::RunConcurrently(h, f, sampler_steps, noise);
#else
  return {SampleWindow(head_net, sampler_steps, head_prefix, head_c, head_T, noise),
          SampleWindow(face_net, sampler_steps, face_prefix, face_c, face_T, noise)};
#endif
}

GeneratedMotion TalkingHeadGeneratorImpl::Sample(const SpeechFeatures& sp,
                                                 const SamplerConfig& sampler, uint64_t seed,
                                                 const std::vector<uint64_t>& row_seeds) {
  SampleOptions o;
  o.seed = seed;
  o.row_seeds = row_seeds;
  return Sample(sp, sampler, o);
}

namespace {

// The noise of one Sample call, from a private copy of the device's generator
// (or of the CPU's, with host_noise), seeded here: drawn on the device (no
// copies in the loop), repeatable for a seed on one device type, and leaving
// the global generator alone.
class NoiseSource {
 public:
  NoiseSource(const SampleOptions& options, const c10::Device& device)
      : device_(device),
        opts_(at::TensorOptions()
                  .dtype(at::kFloat)
                  .device(options.host_noise ? c10::Device(c10::kCPU) : device)),
        gen_(Seeded(options.seed)) {}
  at::Tensor Draw(at::IntArrayRef shape) { return at::randn(shape, gen_, opts_).to(device_); }
  // One x_T per generator (B, T_w, D), reused by every window (DiffPoseTalk):
  // from the call's seed, or row b from row_seeds[b].
  std::pair<at::Tensor, at::Tensor> InitialNoise(int64_t b, int64_t tw, int64_t face_dim,
                                                 int64_t head_dim,
                                                 const std::vector<uint64_t>& row_seeds) {
    if (row_seeds.empty()) {
      at::Tensor face_T = Draw({b, tw, face_dim});
      return {face_T, Draw({b, tw, head_dim})};
    }
    ETHEAD_CHECK(static_cast<int64_t>(row_seeds.size()) == b, "generator: ", row_seeds.size(),
                 " row seeds for a batch of ", b);
    std::vector<at::Tensor> f, h;
    for (uint64_t s : row_seeds) {
      at::Generator g = Seeded(s);
      f.push_back(at::randn({1, tw, face_dim}, g, opts_));
      h.push_back(at::randn({1, tw, head_dim}, g, opts_));
    }
    return {at::cat(f).to(device_), at::cat(h).to(device_)};
  }

 private:
  at::Generator Seeded(uint64_t seed) const {
    at::Generator g = at::globalContext().defaultGenerator(opts_.device()).clone();
    g.set_current_seed(seed);
    return g;
  }
  c10::Device device_;
  at::TensorOptions opts_;
  at::Generator gen_;
};

// The denoiser inputs of the windows of a batch (B utterances padded to N
// frames): frames past an utterance's length (its own, or the batch's N) are
// padding in every window, so an utterance gets the same result alone or in
// a batch. A window starts at frame `start` of the features; `extent` frames
// (at least the last window's start + T_w) carry the padding mask. The
// streaming sampler (WindowStream) passes the frames of one window and its
// prefix, with start = T_p (frame 0 for the first window).
class WindowInputs {
 public:
  WindowInputs(const SpeechFeatures& sp, int64_t extent, int64_t tw, int64_t tp, Denoiser& face,
               Denoiser& head)
      : sp_(sp), tw_(tw), tp_(tp), b_(sp.content.size(0)), face_(face), head_(head) {
    const int64_t n = sp.content.size(1);
    at::Tensor lengths = at::full({b_}, n, at::kLong);
    if (sp.lengths.defined()) {
      ETHEAD_CHECK(sp.lengths.dim() == 1 && sp.lengths.size(0) == b_,
                   "generator: lengths must be (", b_, ")");
      lengths = sp.lengths.to(at::kCPU, at::kLong);
    }
    // (B, windows · T_w) bool on the device, true = a real frame.
    valid_ =
        (at::arange(extent, at::kLong).unsqueeze(0) < lengths.unsqueeze(1)).to(sp.content.device());
    shortest_ = lengths.min().item<int64_t>();  // on the host
    first_emotion_ = sp.emotion.narrow(1, 0, 1).expand({-1, tp, -1});
    if (sp.enhancement.defined()) first_enh_ = sp.enhancement.narrow(1, 0, 1).expand({-1, tp, -1});
  }

  // The face window starting at frame `start`.
  DenoiserInputs Face(int64_t start) const {
    DenoiserInputs in;
    in.shape = sp_.shape;
    in.emotion = WindowSlice(sp_.emotion, start, tp_, tw_, first_emotion_);
    if (sp_.enhancement.defined())
      in.enhancement = WindowSlice(sp_.enhancement, start, tp_, tw_, first_enh_);
    // A window without padded frames in any row has no mask: the
    // self-attention then runs unmasked (a faster kernel on CUDA).
    if (shortest_ < start + tw_) {
      in.padding = WindowSlice(valid_.unsqueeze(-1), start, tp_, tw_,
                               at::ones({b_, tp_, 1}, valid_.options()))
                       .squeeze(-1)
                       .logical_not();
    }
    in.content = WindowSlice(sp_.content, start, tp_, tw_, face_->StartContent(b_));
    return in;
  }

  // The head window starting at `start`: the face's inputs with the head's
  // start content and the face motion it follows (prefix, then the window `f`).
  DenoiserInputs Head(int64_t start, DenoiserInputs in, const at::Tensor& face_prefix,
                      const at::Tensor& f) const {
    in.content = WindowSlice(sp_.content, start, tp_, tw_, head_->StartContent(b_));
    in.cond_motion = at::cat({face_prefix, f}, 1);
    return in;
  }

 private:
  const SpeechFeatures& sp_;
  int64_t tw_, tp_, b_;
  Denoiser &face_, &head_;
  at::Tensor valid_, first_emotion_, first_enh_;
  int64_t shortest_ = 0;
};

// Border blending (SamplerConfig::border_blend = K > 0): the network also
// predicts the prefix slots, and where its last prefix frame lands, p̂, is
// where the window's first frames continue from. The real last frame p
// differs by δ = p − p̂ (the excess jump at the border); frame k of the
// window (k < K) is moved by δ·(1 − k/K), so the first frame continues from
// p as the network continues from p̂ (an offset blend, as inertialization
// in character animation). p̂ comes from one more denoiser call on the
// finished window at the last sampler step's t (no noise drawn), on the
// window's condition.
class BorderBlend {
 public:
  BorderBlend(int64_t border_blend, int64_t tw, int64_t tp, int64_t last_t,
              const c10::Device& device)
      : blend_(std::min<int64_t>(border_blend, tw)), tp_(tp), last_t_(last_t) {
    if (blend_ > 0)
      weights_ = (1.0 - at::arange(tw, at::TensorOptions().dtype(at::kFloat)) /
                            static_cast<double>(blend_))
                     .clamp_min(0.0)
                     .view({1, tw, 1})
                     .to(device);
  }
  // The sampled window x (B, T_w, D) blended onto `prefix` (B, T_p, D).
  at::Tensor operator()(Denoiser& net, const at::Tensor& prefix, const DenoiserCondition& c,
                        const at::Tensor& x) const {
    if (blend_ == 0 || tp_ == 0) return x;
    const at::Tensor t = at::full({x.size(0)}, last_t_, x.options().dtype(at::kLong));
    const at::Tensor p_hat =
        detail::DenoiseInOwnPrecision(net, at::cat({prefix, x}, 1), t, c).narrow(1, tp_ - 1, 1);
    return x + (prefix.narrow(1, tp_ - 1, 1) - p_hat) * weights_;
  }

 private:
  int64_t blend_, tp_, last_t_;
  at::Tensor weights_;
};

}  // namespace

// The sampling state of one Sample call or one WindowStream: the sampler's
// steps, the noise, the networks that run the steps, the border blend and the
// prefixes the next window continues. Step() samples one window, face then
// head: the one per-window step of the offline loop and of streaming.
struct TalkingHeadGeneratorImpl::Stepper {
  Stepper(TalkingHeadGeneratorImpl& generator, const SamplerConfig& sampler, const SampleOptions& o,
          int64_t batch, const c10::Device& device)
      : g(generator),
        options(o),
        b(batch),
        tw(g.face_config.window),
        tp(g.face_config.prefix),
        sampler_steps(MakeSamplerSteps(g.schedule, sampler)),
        noise(o, device),
        blended(sampler.border_blend, tw, tp, sampler_steps.back().t, device) {
    std::tie(face_T, head_T) =
        noise.InitialNoise(b, tw, g.face_config.motion_dim, g.head_config.motion_dim, o.row_seeds);
    randn = [this](at::IntArrayRef shape) { return noise.Draw(shape); };
    // Graphs capture inference only: no autograd, no dropout.
    graphed = o.cuda_graphs && detail::CudaGraphsAvailable(face_T) && !at::GradMode::is_enabled() &&
              !g.is_training();
    // The networks the sampler steps run: the denoisers, or their bf16 copies.
    face_run = o.bf16 ? g.bf16_->Get(0, g.face) : g.face;
    head_run = o.bf16 ? g.bf16_->Get(1, g.head) : g.head;
    face_prefix = g.face->StartMotion(b);
    head_prefix = g.head->StartMotion(b);
  }

  // A window's conditioning comes from the denoiser itself, once per window,
  // in the precision of the network that runs its steps.
  DenoiserCondition Condition(Denoiser& net, const DenoiserInputs& in) const {
    const DenoiserCondition c = net->Condition(in);
    return options.bf16 ? detail::CastCondition(c, at::kBFloat16) : c;
  }
  at::Tensor SampleOne(int which, const at::Tensor& prefix_motion, const DenoiserCondition& c,
                       const at::Tensor& x_T) {
    Denoiser& net = which == 0 ? face_run : head_run;
    return graphed ? g.SampleWindowGraphed(which, net, sampler_steps, prefix_motion, c, x_T, randn)
                   : g.SampleWindow(net, sampler_steps, prefix_motion, c, x_T, randn);
  }

  // The next window (number `window`), starting at frame `start` of `inputs`:
  // face (B, T_w, D_face), then head (B, T_w, D_head), noise drawn in that
  // order. Every window but the first continues real frames: its border is
  // blended (the first's prefix is the learned start).
  std::pair<at::Tensor, at::Tensor> Step(const WindowInputs& inputs, int64_t start) {
    const DenoiserInputs face_in = inputs.Face(start);
    const DenoiserCondition face_c = Condition(g.face, face_in);
    at::Tensor f = SampleOne(0, face_prefix, face_c, face_T);
    if (window > 0) f = blended(face_run, face_prefix, face_c, f);
    const DenoiserCondition head_c = Condition(g.head, inputs.Head(start, face_in, face_prefix, f));
    at::Tensor h = SampleOne(1, head_prefix, head_c, head_T);
    if (window > 0) h = blended(head_run, head_prefix, head_c, h);
    if (tp > 0) {
      face_prefix = f.narrow(1, tw - tp, tp);
      head_prefix = h.narrow(1, tw - tp, tp);
    }
    ++window;
    return {f, h};
  }

  TalkingHeadGeneratorImpl& g;
  SampleOptions options;
  int64_t b, tw, tp;
  std::vector<SamplerStep> sampler_steps;
  NoiseSource noise;
  NoiseFn randn;
  BorderBlend blended;
  at::Tensor face_T, head_T;  // (B, T_w, D): one initial noise for every window
  bool graphed = false;
  Denoiser face_run{nullptr}, head_run{nullptr};
  at::Tensor face_prefix, head_prefix;  // (B, T_p, D) the frames the next window continues
  int64_t window = 0;                   // windows sampled so far
};

GeneratedMotion TalkingHeadGeneratorImpl::Sample(const SpeechFeatures& sp,
                                                 const SamplerConfig& sampler,
                                                 const SampleOptions& options) {
  ETHEAD_CHECK(sp.content.defined() && sp.content.dim() == 3,
               "generator: content must be (B, N, C)");
  const int64_t b = sp.content.size(0), n = sp.content.size(1);
  const int64_t tw = face_config.window, tp = face_config.prefix;
  const int64_t windows = (n + tw - 1) / tw;
  Stepper st(*this, sampler, options, b, sp.content.device());
  const WindowInputs inputs(sp, windows * tw, tw, tp, face, head);
  std::vector<at::Tensor> face_out, head_out;

  if (!(st.graphed && options.overlap_windows)) {
    // Eagerly (or with graphs one window after the other): window by window,
    // the step streaming runs too.
    for (int64_t w = 0; w < windows; ++w) {
      auto [f, h] = st.Step(inputs, w * tw);
      face_out.push_back(f);
      head_out.push_back(h);
    }
    return {at::cat(face_out, 1).narrow(1, 0, n), at::cat(head_out, 1).narrow(1, 0, n)};
  }

  // With graphs, face window w + 1 needs only face window w, so it runs
  // together with head window w (RunConcurrently), the same result as Step()
  // window by window. The noise is drawn in the same order: face 0, head 0,
  // face 1, head 1, ... Each window's conditioning is computed once
  // (Denoiser::Condition), for its sampling and its border blend.
  at::Tensor face_prefix = st.face_prefix, head_prefix = st.head_prefix;
  DenoiserInputs face_in = inputs.Face(0);
  at::Tensor f = st.SampleOne(0, face_prefix, st.Condition(face, face_in), st.face_T);
  for (int64_t w = 0; w < windows; ++w) {
    const DenoiserCondition head_c =
        st.Condition(head, inputs.Head(w * tw, face_in, face_prefix, f));
    const at::Tensor next_face_prefix = tp > 0 ? f.narrow(1, tw - tp, tp) : face_prefix;
    at::Tensor h, next_f;
    DenoiserInputs next_face_in;
    DenoiserCondition next_face_c;
    if (w + 1 < windows) {
      next_face_in = inputs.Face((w + 1) * tw);
      next_face_c = st.Condition(face, next_face_in);
    }
    if (w + 1 == windows) {
      h = st.SampleOne(1, head_prefix, head_c, st.head_T);
    } else {
      std::tie(h, next_f) = SampleHeadAndNextFaceGraphed(
          st.sampler_steps, st.head_run, head_prefix, head_c, st.head_T, st.face_run,
          next_face_prefix, next_face_c, st.face_T, st.randn);
    }
    if (w > 0) h = st.blended(st.head_run, head_prefix, head_c, h);
    if (next_f.defined()) next_f = st.blended(st.face_run, next_face_prefix, next_face_c, next_f);
    face_out.push_back(f);
    head_out.push_back(h);
    if (tp > 0) head_prefix = h.narrow(1, tw - tp, tp);
    face_prefix = next_face_prefix;
    face_in = std::move(next_face_in);
    f = next_f;
  }
  return {at::cat(face_out, 1).narrow(1, 0, n), at::cat(head_out, 1).narrow(1, 0, n)};
}

WindowStream::WindowStream(TalkingHeadGenerator generator, const SamplerConfig& sampler,
                           const SampleOptions& options, int64_t batch, const c10::Device& device)
    : generator_(std::move(generator)),
      stepper_(std::make_unique<TalkingHeadGeneratorImpl::Stepper>(*generator_, sampler, options,
                                                                   batch, device)) {}

WindowStream::~WindowStream() = default;

int64_t WindowStream::windows() const { return stepper_->window; }

GeneratedMotion WindowStream::Next(const SpeechFeatures& sp) {
  ETHEAD_CHECK(sp.content.defined() && sp.content.dim() == 3 && sp.emotion.defined() &&
                   sp.emotion.dim() == 3 && sp.content.size(0) == stepper_->b,
               "WindowStream: content and emotion must be (", stepper_->b, ", frames, C)");
  const int64_t tw = stepper_->tw, tp = stepper_->tp, n = sp.content.size(1);
  const int64_t start = stepper_->window == 0 ? 0 : tp;  // the window's first frame in `sp`
  ETHEAD_CHECK(n > start && n <= start + tw && sp.emotion.size(1) == n, "WindowStream: window ",
               stepper_->window, " takes ", start, " prefix frames and 1 to ", tw,
               " window frames, got ", n, " frames (emotion ", sp.emotion.size(1), ")");
  ETHEAD_CHECK(!sp.lengths.defined(), "WindowStream: no lengths (a short window is the last)");
  const WindowInputs inputs(sp, start + tw, tw, tp, generator_->face, generator_->head);
  auto [f, h] = stepper_->Step(inputs, start);
  const int64_t real = n - start;
  return {f.narrow(1, 0, real), h.narrow(1, 0, real)};
}

}  // namespace ethead::diffusion
