#include "ethead/pipeline/streaming.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <vector>

#include "ethead/audio/decode.h"
#include "ethead/audio/stream_resample.h"
#include "ethead/backbones/align.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/tensor_checks.h"
#include "talking_head_impl.h"

namespace ethead::pipeline {

// ---------------------------------------------------------------------------
// MotionStream

struct MotionStream::Impl {
  model::TalkingHeadModel* model;
  c10::Device device{c10::kCPU};
  int64_t tw, tp;
  at::Tensor shape;  // (1, 100) on the device
  std::unique_ptr<diffusion::WindowStream> windows;
  // Pushed frames not yet needed by every later window: frames [base, pushed).
  at::Tensor content, emotion;  // (pushed - base, C) CPU
  at::Tensor enhancement;       // (pushed - base, E) CPU; undefined without enhancement
  int64_t base = 0, pushed = 0, emitted = 0;

  // Frames [from, to) of the buffer, on the device, (1, to - from, C).
  at::Tensor Slice(const at::Tensor& x, int64_t from, int64_t to) const {
    return x.narrow(0, from - base, to - from).unsqueeze(0).to(device);
  }
};

MotionStream::MotionStream(model::TalkingHeadModel& model, const diffusion::SamplerConfig& sampler,
                           const diffusion::SampleOptions& options, const at::Tensor& shape)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.model = &model;
  m.device = model.stats().face_mean.device();
  m.tw = model.config().window;
  m.tp = model.config().prefix;
  ETHEAD_CHECK(!shape.defined() || shape.numel() == flame::kNumShape, "shape has ", shape.numel(),
               " values, expected ", flame::kNumShape);
  const at::Tensor s =
      shape.defined() ? shape.to(at::kFloat).reshape({-1}) : at::zeros({flame::kNumShape});
  m.shape = s.unsqueeze(0).to(m.device);
  m.windows =
      std::make_unique<diffusion::WindowStream>(model.generator(), sampler, options, 1, m.device);
  m.content = at::empty({0, model.config().face.content_dim});
  m.emotion = at::empty({0, model.config().face.emotion_dim});
  if (model.config().face.enhancement_dim > 0)
    m.enhancement = at::empty({0, model.config().face.enhancement_dim});
}

MotionStream::~MotionStream() = default;

int64_t MotionStream::frames_pushed() const { return impl_->pushed; }
int64_t MotionStream::frames_emitted() const { return impl_->emitted; }

void MotionStream::Push(const at::Tensor& content, const at::Tensor& emotion,
                        const at::Tensor& enhancement) {
  Impl& m = *impl_;
  ETHEAD_CHECK(content.dim() == 2 && emotion.dim() == 2 && content.size(0) == emotion.size(0) &&
                   content.size(1) == m.content.size(1) && emotion.size(1) == m.emotion.size(1),
               "MotionStream: expected content (k, ", m.content.size(1), ") and emotion (k, ",
               m.emotion.size(1), "), got ", content.sizes(), " and ", emotion.sizes());
  if (m.enhancement.defined()) {
    ETHEAD_CHECK(enhancement.defined() && enhancement.dim() == 2 &&
                     enhancement.size(0) == content.size(0) &&
                     enhancement.size(1) == m.enhancement.size(1),
                 "MotionStream: the model's input enhancement needs enhancement (", content.size(0),
                 ", ", m.enhancement.size(1), "), got ",
                 enhancement.defined() ? c10::str(enhancement.sizes()) : std::string("none"));
  } else {
    ETHEAD_CHECK(!enhancement.defined(),
                 "MotionStream: enhancement features for a model without input enhancement");
  }
  if (content.size(0) == 0) return;
  m.content = at::cat({m.content, content.to(at::kCPU, at::kFloat)});
  m.emotion = at::cat({m.emotion, emotion.to(at::kCPU, at::kFloat)});
  if (m.enhancement.defined())
    m.enhancement = at::cat({m.enhancement, enhancement.to(at::kCPU, at::kFloat)});
  m.pushed += content.size(0);
}

StreamFrames MotionStream::Pull(int64_t max_windows, bool last) {
  Impl& m = *impl_;
  std::vector<at::Tensor> exp, jaw, neck;
  StreamFrames out;
  out.first = m.emitted;
  for (int64_t done = 0; max_windows < 0 || done < max_windows; ++done) {
    const int64_t a = m.emitted, b = std::min(a + m.tw, m.pushed);
    if (b <= a || (b - a < m.tw && !last)) break;
    const int64_t from = a == 0 ? 0 : a - m.tp;  // the window's prefix frames first
    diffusion::SpeechFeatures sp;
    sp.content = m.Slice(m.content, from, b);
    sp.emotion = m.Slice(m.emotion, from, b);
    if (m.enhancement.defined()) sp.enhancement = m.Slice(m.enhancement, from, b);
    sp.shape = m.shape;
    const diffusion::GeneratedMotion g = m.windows->Next(sp);
    const model::FlameMotion f = m.model->ToFlame(g.face, g.head);
    exp.push_back(f.exp[0].cpu());
    jaw.push_back(f.jaw[0].cpu());
    neck.push_back(f.neck[0].cpu());
    m.emitted = b;
    // Keep the prefix of the next window.
    const int64_t keep_from = std::max<int64_t>(m.base, m.emitted - m.tp);
    m.content = m.content.narrow(0, keep_from - m.base, m.pushed - keep_from);
    m.emotion = m.emotion.narrow(0, keep_from - m.base, m.pushed - keep_from);
    if (m.enhancement.defined())
      m.enhancement = m.enhancement.narrow(0, keep_from - m.base, m.pushed - keep_from);
    m.base = keep_from;
  }
  if (exp.empty()) {
    out.exp = at::empty({0, flame::kNumExpression});
    out.jaw = at::empty({0, 3});
    out.neck = at::empty({0, 3});
    return out;
  }
  out.exp = at::cat(exp).contiguous();
  out.jaw = at::cat(jaw).contiguous();
  out.neck = at::cat(neck).contiguous();
  // Checked before anyone writes them (a NaN weight, an overflow).
  io::CheckFinite(out.exp, "generated 'exp'");
  io::CheckFinite(out.jaw, "generated 'jaw'");
  io::CheckFinite(out.neck, "generated 'neck'");
  return out;
}

// ---------------------------------------------------------------------------
// SpeechStream

struct SpeechStream::Impl {
  TalkingHead::Impl* head;
  at::Tensor shape;
  diffusion::SampleOptions sample_options;
  std::unique_ptr<MotionStream> motion;
  int64_t tw = 32, spf = 640;          // frames per window, samples per motion frame
  int64_t context = 0, lookahead = 0;  // samples
  // The audio from sample `audio_base` on (earlier samples no window needs).
  std::vector<float> audio;
  int64_t audio_base = 0, received = 0;
  int64_t featurized = 0;  // frames whose features were pushed to `motion`
  bool ended = false;
  double rate = 0;  // the input's rate (0: none yet)
  std::unique_ptr<audio::StreamingResampler> resampler;

  const model::TalkingHeadConfig& config() const { return head->model->config(); }
  // Window w's frames are [w·T_w, (w + 1)·T_w); the last may be short.
  int64_t Total() const {
    return ended ? backbones::MotionFrames(received, audio::kSpeechRate, config().features.fps)
                 : -1;
  }
  int64_t Needed(int64_t w) const { return (w + 1) * tw * spf + lookahead; }
  // Where the features of the window starting at frame `a` begin: `context`
  // before it, down to the motion-frame grid (so the slice's frames are the
  // stream's), never before 0.
  int64_t SliceStart(int64_t a) const {
    const int64_t s = a * spf - context;
    return s <= 0 ? 0 : (s / spf) * spf;
  }

  void Append(const std::vector<float>& x) {
    audio.insert(audio.end(), x.begin(), x.end());
    received += static_cast<int64_t>(x.size());
  }

  // Computes and pushes the features of the next window, if it can be.
  bool FeaturizeNext() {
    const int64_t a = featurized;
    const int64_t w = a / tw;
    int64_t b = a + tw, s1 = Needed(w);
    if (ended) {
      const int64_t total = Total();
      if (a >= total) return false;
      b = std::min(b, total);
      s1 = std::min(s1, received);
    } else if (received < s1) {
      return false;
    }
    const int64_t s0 = SliceStart(a);
    const float* x = audio.data() + (s0 - audio_base);
    const model::SpeechFeatureFrames f = head->featurizer->Compute(x, s1 - s0);
    const int64_t first = a - s0 / spf;
    ETHEAD_CHECK(f.content.size(0) >= first + (b - a), "streaming features: ", f.content.size(0),
                 " frames from samples [", s0, ", ", s1, "), frames [", a, ", ", b, ") needed");
    const bool enhanced = config().face.enhancement_dim > 0;
    ETHEAD_CHECK(!enhanced || f.enhancement.defined(),
                 "streaming features: the model has input enhancement, its featurizer gave none");
    const model::MotionStats& st = head->stats_cpu;
    motion->Push(
        st.NormaliseContent(f.content.narrow(0, first, b - a)),
        st.NormaliseEmotion(f.emotion.narrow(0, first, b - a)),
        enhanced ? st.NormaliseEnhancement(f.enhancement.narrow(0, first, b - a)) : at::Tensor());
    featurized = b;
    // The next window's features start no earlier than this.
    const int64_t keep = std::min(SliceStart(featurized), received);
    if (keep > audio_base) {
      audio.erase(audio.begin(), audio.begin() + (keep - audio_base));
      audio_base = keep;
    }
    return true;
  }

  void NewMotion() {
    motion =
        std::make_unique<MotionStream>(*head->model, head->options.sampler, sample_options, shape);
    audio.clear();
    audio_base = received = featurized = 0;
    ended = false;
    rate = 0;
    resampler.reset();
  }
};

SpeechStream::SpeechStream(TalkingHead::Impl& head, const at::Tensor& shape)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.head = &head;
  const InferenceOptions& options = head.options;
  options.stream.Validate();
  m.tw = m.config().window;
  const double spf = audio::kSpeechRate / m.config().features.fps;
  ETHEAD_CHECK(std::abs(spf - std::round(spf)) < 1e-9, "checkpoint '", head.checkpoint,
               "': streaming needs a whole number of samples per motion frame, ",
               audio::kSpeechRate, " Hz at ", m.config().features.fps, " fps gives ", spf);
  m.spf = std::llround(spf);
  m.context = std::llround(options.stream.context_ms * audio::kSpeechRate / 1000.0);
  m.lookahead = std::llround(options.stream.lookahead_ms * audio::kSpeechRate / 1000.0);
  ETHEAD_CHECK(!shape.defined() || shape.numel() == flame::kNumShape, "shape has ", shape.numel(),
               " values, expected ", flame::kNumShape);
  if (shape.defined()) io::CheckFinite(shape, "shape");
  m.shape = shape;
  // As TalkingHead's utterance 0 of a call: seed, and its row seed.
  m.sample_options = head.SampleOptions(options.seed);
  m.sample_options.row_seeds = {options.seed};
  c10::InferenceMode guard;
  m.NewMotion();
  if (options.stream.warmup && head.device.is_cuda()) {
    std::lock_guard<std::mutex> lock(head.mu);
    // A full window and a short (padded) one: the graphs of both kinds.
    for (int64_t k : {m.tw, m.tw - 1}) {
      if (k < 1) continue;
      MotionStream warm(*head.model, options.sampler, m.sample_options, shape);
      const int64_t e = m.config().face.enhancement_dim;
      warm.Push(at::zeros({k, m.config().face.content_dim}),
                at::zeros({k, m.config().face.emotion_dim}),
                e > 0 ? at::zeros({k, e}) : at::Tensor());
      warm.Pull(-1, /*last=*/true);
    }
  }
}

SpeechStream::~SpeechStream() = default;

void SpeechStream::Push(double sample_rate, const float* samples, int64_t n) {
  Impl& m = *impl_;
  ETHEAD_CHECK(!m.ended, "streaming: Push after the input ended");
  ETHEAD_CHECK(n >= 0, "streaming: a negative sample count ", n);
  ETHEAD_CHECK(std::isfinite(sample_rate) && sample_rate >= 1000 && sample_rate <= 768000,
               "streaming: sample rate ", sample_rate, " Hz is outside [1000, 768000] Hz");
  ETHEAD_CHECK(m.rate == 0 || m.rate == sample_rate, "streaming: audio at ", sample_rate,
               " Hz after audio at ", m.rate, " Hz (one rate per stream; Restart for another)");
  if (m.rate == 0) {
    m.rate = sample_rate;
    if (sample_rate != audio::kSpeechRate)
      m.resampler = std::make_unique<audio::StreamingResampler>(sample_rate, audio::kSpeechRate);
  }
  if (n == 0) return;
  audio::CheckSignal(samples, n, StrCat("streaming audio (samples ", m.received, " on)"));
  if (m.resampler)
    m.Append(m.resampler->Push(samples, n));
  else
    m.Append(std::vector<float>(samples, samples + n));
}

StreamFrames SpeechStream::Pull(int64_t max_windows) {
  Impl& m = *impl_;
  c10::InferenceMode guard;
  if (m.ended) {
    ETHEAD_CHECK(m.received > 0, "streaming audio: no samples before the input ended");
    ETHEAD_CHECK(m.received >= model::kMinSamples, "streaming audio: too short (", m.received,
                 " samples at 16 kHz; the speech backbones' receptive field of ",
                 model::kMinSamples, " samples (25 ms) is the least)");
  }
  std::lock_guard<std::mutex> lock(m.head->mu);
  // Features of every window that can be generated, then the windows.
  const int64_t limit = max_windows < 0 ? -1 : max_windows;
  while ((limit < 0 || m.featurized - m.motion->frames_emitted() < limit * m.tw) &&
         m.FeaturizeNext()) {
  }
  return m.motion->Pull(max_windows, m.ended);
}

void SpeechStream::EndInput() {
  Impl& m = *impl_;
  if (m.ended) return;
  if (m.resampler) m.Append(m.resampler->Finish());
  m.ended = true;
}

StreamFrames SpeechStream::Finish() {
  EndInput();
  return Pull();
}

void SpeechStream::Restart() {
  c10::InferenceMode guard;
  impl_->NewMotion();
}

int64_t SpeechStream::samples() const { return impl_->received; }
int64_t SpeechStream::frames_emitted() const { return impl_->motion->frames_emitted(); }
int64_t SpeechStream::total_frames() const { return impl_->Total(); }
bool SpeechStream::done() const {
  return impl_->ended && impl_->motion->frames_emitted() >= impl_->Total();
}
int64_t SpeechStream::window() const { return impl_->tw; }
double SpeechStream::fps() const { return impl_->config().features.fps; }
int64_t SpeechStream::SamplesNeeded(int64_t w) const { return impl_->Needed(w); }

}  // namespace ethead::pipeline
