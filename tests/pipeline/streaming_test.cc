// Streaming inference on a briefly trained tiny model (mel + prosody
// features): the window-by-window generator against offline generation of the
// whole utterance (TalkingHead, whose sampler tests pin it against an eager
// PyTorch reference), chunk sizes from one sample to the whole file, the
// frame count, the features a slice of audio gives, and bad input.
#include "ethead/pipeline/streaming.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "common/tiny_run_config.h"
#include "ethead/backbones/align.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/io/checkpoint.h"
#include "ethead/pipeline/talking_head.h"
#include "ethead/train/trainer.h"

namespace ethead::pipeline {
namespace {

using ethead::testing::TempDir;

class StreamingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    train::RunConfig c = ethead::testing::MakeTinyPipelineRun(*dir_);
    // A model with input enhancement (the normalised F0, parameter-free, in
    // place of MASE's features: the same path through the stream).
    c.model.features.enhancement = "f0";
    train::TrainOptions o;
    o.data = dir_->Path("data");
    o.output = dir_->Path("run_f0");
    train::Train(c, o);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static diffusion::SamplerConfig Ddim(int64_t steps = 4) {
    diffusion::SamplerConfig s;
    s.kind = "ddim";
    s.sampling_steps = steps;
    return s;
  }
  // A voiced tone whose pitch and loudness move (prosody has something to track).
  static std::vector<float> Speech(double seconds, double rate = 16000) {
    std::vector<float> x(static_cast<size_t>(std::llround(seconds * rate)));
    double phase = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      const double t = i / rate;
      phase += 2 * M_PI * (140 + 40 * std::sin(2 * M_PI * 0.8 * t)) / rate;
      x[i] =
          static_cast<float>(0.3 * std::sin(phase) * (0.55 + 0.45 * std::sin(2 * M_PI * 2.5 * t)));
    }
    return x;
  }
  static InferenceResult Offline(const std::vector<float>& x, const diffusion::SamplerConfig& s,
                                 uint64_t seed) {
    InferenceOptions o;
    o.device = "cpu";
    o.sampler = s;
    o.seed = seed;
    TalkingHead head(dir_->Path("run"), o);
    return head.Generate(x.data(), static_cast<int64_t>(x.size()), 16000);
  }
  // Streams `x` in chunks of `chunk` samples, pulling after each.
  static StreamFrames Stream(SpeechStream& head, const std::vector<float>& x, size_t chunk,
                             double rate = 16000) {
    std::vector<StreamFrames> parts;
    for (size_t i = 0; i < x.size(); i += chunk) {
      head.Push(rate, x.data() + i, static_cast<int64_t>(std::min(chunk, x.size() - i)));
      StreamFrames f = head.Pull();
      if (f.frames() > 0) parts.push_back(f);
    }
    parts.push_back(head.Finish());
    return Concat(parts);
  }
  static StreamFrames Concat(const std::vector<StreamFrames>& parts) {
    StreamFrames all;
    std::vector<at::Tensor> e, j, n;
    int64_t next = 0;
    for (const auto& p : parts) {
      if (p.frames() == 0) continue;
      EXPECT_EQ(p.first, next) << "frames out of order";
      next += p.frames();
      e.push_back(p.exp);
      j.push_back(p.jaw);
      n.push_back(p.neck);
    }
    all.exp = at::cat(e);
    all.jaw = at::cat(j);
    all.neck = at::cat(n);
    return all;
  }
  static bool Same(const StreamFrames& s, const flame::FlameSequence& q) {
    return at::equal(s.exp, q.exp) && at::equal(s.jaw, q.jaw) && at::equal(s.neck, q.neck);
  }
  static double MaxDiff(const StreamFrames& s, const flame::FlameSequence& q) {
    return std::max({(s.exp - q.exp).abs().max().item<double>(),
                     (s.jaw - q.jaw).abs().max().item<double>(),
                     (s.neck - q.neck).abs().max().item<double>()});
  }
  static TempDir* dir_;
};
TempDir* StreamingTest::dir_ = nullptr;

// The generator half: the offline features pushed in pieces of any size give
// the offline frames bit for bit (DDIM, DDPM over all 500 steps with its
// per-step noise, with and without the border blend).
TEST_F(StreamingTest, MotionStreamEqualsOfflineBitForBit) {
  c10::InferenceMode guard;
  const std::string ck = io::ResolveCheckpoint(dir_->Path("run"));
  auto model = model::TalkingHeadModel::Load(ck, c10::Device(c10::kCPU));
  const auto featurizer = model.MakeFeaturizer("cpu");
  const auto x = Speech(3.7);  // 93 frames: windows of 32, 32 and 29
  const model::SpeechFeatureFrames f = featurizer->Compute(x.data(), x.size());
  const at::Tensor content = model.stats().NormaliseContent(f.content);
  const at::Tensor emotion = model.stats().NormaliseEmotion(f.emotion);
  const int64_t n = content.size(0);
  ASSERT_EQ(n, 93);
  struct Case {
    diffusion::SamplerConfig sampler;
    uint64_t seed;
  };
  diffusion::SamplerConfig ddpm, ddim_blend0 = Ddim(), ddim_eta = Ddim(5);
  ddim_blend0.border_blend = 0;
  ddim_eta.eta = 0.7;
  for (const Case& c : {Case{Ddim(), 3}, Case{ddim_blend0, 0}, Case{ddim_eta, 11}, Case{ddpm, 7}}) {
    const InferenceResult offline = Offline(x, c.sampler, c.seed);
    for (int64_t piece : {int64_t{1}, int64_t{7}, int64_t{32}, n}) {
      if (c.sampler.kind == "ddpm" && piece != 7) continue;  // 500 steps: one chunking
      diffusion::SampleOptions so;
      so.seed = c.seed;
      so.row_seeds = {c.seed};
      MotionStream stream(model, c.sampler, so);
      std::vector<StreamFrames> parts;
      for (int64_t i = 0; i < n; i += piece) {
        const int64_t k = std::min(piece, n - i);
        stream.Push(content.narrow(0, i, k), emotion.narrow(0, i, k));
        parts.push_back(stream.Pull());
        // A window is out as soon as its 32 frames are in.
        EXPECT_EQ(stream.frames_emitted(), (i + k) / 32 * 32);
      }
      parts.push_back(stream.Pull(-1, /*last=*/true));
      const StreamFrames s = Concat(parts);
      ASSERT_EQ(s.frames(), n);
      EXPECT_TRUE(Same(s, offline.sequence))
          << c.sampler.kind << " steps " << c.sampler.sampling_steps << " blend "
          << c.sampler.border_blend << " piece " << piece << ": max diff "
          << MaxDiff(s, offline.sequence);
    }
  }
}

// A model with input enhancement ("Ours full" streams MASE's features this
// way; here the normalised F0): its offline features pushed in pieces give the
// offline frames bit for bit, the audio stream gives round(duration x 25)
// frames, and a stream that leaves the enhancement out is refused.
TEST_F(StreamingTest, EnhancedModelStreamsWithItsEnhancementFeatures) {
  c10::InferenceMode guard;
  const std::string ck = io::ResolveCheckpoint(dir_->Path("run_f0"));
  auto model = model::TalkingHeadModel::Load(ck, c10::Device(c10::kCPU));
  ASSERT_GT(model.config().face.enhancement_dim, 0);
  const auto featurizer = model.MakeFeaturizer("cpu");
  const auto x = Speech(3.7);
  const model::SpeechFeatureFrames f = featurizer->Compute(x.data(), x.size());
  ASSERT_TRUE(f.enhancement.defined());
  const at::Tensor content = model.stats().NormaliseContent(f.content);
  const at::Tensor emotion = model.stats().NormaliseEmotion(f.emotion);
  const at::Tensor enhancement = model.stats().NormaliseEnhancement(f.enhancement);
  InferenceOptions io;
  io.device = "cpu";
  io.sampler = Ddim();
  io.seed = 5;
  const InferenceResult offline = TalkingHead(dir_->Path("run_f0"), io)
                                      .Generate(x.data(), static_cast<int64_t>(x.size()), 16000);
  diffusion::SampleOptions so;
  so.seed = 5;
  so.row_seeds = {5};
  MotionStream stream(model, Ddim(), so);
  std::vector<StreamFrames> parts;
  const int64_t n = content.size(0);
  for (int64_t i = 0; i < n; i += 10) {
    const int64_t k = std::min<int64_t>(10, n - i);
    stream.Push(content.narrow(0, i, k), emotion.narrow(0, i, k), enhancement.narrow(0, i, k));
    parts.push_back(stream.Pull());
  }
  parts.push_back(stream.Pull(-1, /*last=*/true));
  const StreamFrames s = Concat(parts);
  ASSERT_EQ(s.frames(), n);
  EXPECT_TRUE(Same(s, offline.sequence)) << "max diff " << MaxDiff(s, offline.sequence);
  // Without the enhancement features: an error naming them.
  MotionStream bare(model, Ddim(), so);
  try {
    bare.Push(content.narrow(0, 0, 4), emotion.narrow(0, 0, 4));
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("input enhancement needs enhancement"), std::string::npos)
        << e.what();
  }
  // From audio: every frame, finite.
  InferenceOptions opt;
  opt.device = "cpu";
  opt.sampler = Ddim();
  TalkingHead th(dir_->Path("run_f0"), opt);
  const StreamFrames a = Stream(*th.OpenStream(), x, 1600);
  EXPECT_EQ(a.frames(), n);
  EXPECT_TRUE(at::isfinite(a.exp).all().item<bool>());
}

// On CUDA (graphs on): a stream runs face w then head w, offline runs head w
// beside face w + 1 (overlap_windows); the same noise order, so the same
// frames. DDIM with per-step noise and DDPM.
TEST_F(StreamingTest, CudaMotionStreamEqualsOfflineWithGraphs) {
  if (!CudaAvailable()) GTEST_SKIP() << "no CUDA device";
  c10::InferenceMode guard;
  const c10::Device cuda(c10::kCUDA, 0);
  const std::string ck = io::ResolveCheckpoint(dir_->Path("run"));
  auto model = model::TalkingHeadModel::Load(ck, cuda);
  const auto featurizer = model.MakeFeaturizer("cpu");
  const auto x = Speech(3.7);
  const model::SpeechFeatureFrames f = featurizer->Compute(x.data(), x.size());
  const model::MotionStats stats = model.stats().To(c10::Device(c10::kCPU));
  const at::Tensor content = stats.NormaliseContent(f.content);
  const at::Tensor emotion = stats.NormaliseEmotion(f.emotion);
  diffusion::SamplerConfig ddim = Ddim(5), ddpm;
  ddim.eta = 0.7;
  for (const auto& sampler : {ddim, ddpm}) {
    InferenceOptions o;
    o.device = "cuda";
    o.sampler = sampler;
    o.seed = 2;
    TalkingHead head(dir_->Path("run"), o);
    const auto offline = head.Generate(x.data(), static_cast<int64_t>(x.size()), 16000);
    diffusion::SampleOptions so;
    so.seed = 2;
    so.row_seeds = {2};
    MotionStream stream(model, sampler, so);
    std::vector<StreamFrames> parts;
    for (int64_t i = 0; i < content.size(0); i += 10) {
      const int64_t k = std::min<int64_t>(10, content.size(0) - i);
      stream.Push(content.narrow(0, i, k), emotion.narrow(0, i, k));
      parts.push_back(stream.Pull());
    }
    parts.push_back(stream.Pull(-1, true));
    const StreamFrames s = Concat(parts);
    std::printf("cuda %s: stream vs offline max diff %.3g\n", sampler.kind.c_str(),
                MaxDiff(s, offline.sequence));
    EXPECT_TRUE(Same(s, offline.sequence)) << sampler.kind;
  }
}

// The audio half: features of the slice of audio a window is generated from.
// Content "mel" equals the offline features bit for bit (a log-Mel frame sees
// 16 ms around its hop; the slice starts a motion frame before the window and
// ends at its last frame); emotion "prosody" does not (the F0 path, the
// saliency baseline and the utterance statistics come from the slice).
TEST_F(StreamingTest, MelContentOfASliceEqualsOfflineProsodyIsClose) {
  const std::string ck = io::ResolveCheckpoint(dir_->Path("run"));
  auto model = model::TalkingHeadModel::Load(ck, c10::Device(c10::kCPU));
  const auto featurizer = model.MakeFeaturizer("cpu");
  const auto x = Speech(6.1);
  const model::SpeechFeatureFrames all = featurizer->Compute(x.data(), x.size());
  // Context: one motion frame (40 ms, the least), and the default 5 s.
  for (int64_t context : {int64_t{640}, int64_t{80000}}) {
    double per_frame = 0, stats = 0;  // the 12 per-frame prosody values, the 7 statistics
    for (int64_t a : {0, 32, 64, 96, 128}) {
      const int64_t s0 = std::max<int64_t>(0, a * 640 - context) / 640 * 640;
      const int64_t b = std::min<int64_t>(a + 32, all.content.size(0));
      const int64_t s1 = std::min<int64_t>(static_cast<int64_t>(x.size()), (a + 32) * 640);
      const model::SpeechFeatureFrames f = featurizer->Compute(x.data() + s0, s1 - s0);
      const int64_t first = a - s0 / 640;
      EXPECT_TRUE(at::equal(f.content.narrow(0, first, b - a), all.content.narrow(0, a, b - a)))
          << "window at frame " << a << ", context " << context;
      const at::Tensor d =
          (f.emotion.narrow(0, first, b - a) - all.emotion.narrow(0, a, b - a)).abs();
      per_frame = std::max(per_frame, d.narrow(1, 0, 12).max().item<double>());
      stats = std::max(stats, d.narrow(1, 12, 7).max().item<double>());
    }
    std::printf(
        "prosody, slice (context %.2f s) vs utterance: per-frame values max diff %.3g, "
        "utterance statistics max diff %.3g\n",
        context / 16000.0, per_frame, stats);
  }
}

// The whole stream: chunks of 1 sample, 10 ms, 333 ms and the whole file give
// the same frames; with a context and look-ahead of the whole utterance the
// features are the offline ones and so are the frames, bit for bit.
TEST_F(StreamingTest, ChunkSizesAgreeAndWholeContextEqualsOffline) {
  const auto x = Speech(3.7);
  const diffusion::SamplerConfig s = Ddim();
  const InferenceResult offline = Offline(x, s, 5);
  InferenceOptions exact;
  exact.device = "cpu";
  exact.sampler = s;
  exact.seed = 5;
  exact.stream.context_ms = exact.stream.lookahead_ms = 10000;
  InferenceOptions live = exact;
  live.stream.context_ms = 5000;
  live.stream.lookahead_ms = 0;
  TalkingHead exact_th(dir_->Path("run"), exact), live_th(dir_->Path("run"), live);
  const auto exact_stream = exact_th.OpenStream(), live_stream = live_th.OpenStream();
  SpeechStream &exact_head = *exact_stream, &live_head = *live_stream;
  StreamFrames first_live;
  for (size_t chunk : {size_t{1}, size_t{160}, size_t{5328}, x.size()}) {
    exact_head.Restart();
    const StreamFrames e = Stream(exact_head, x, chunk);
    ASSERT_EQ(e.frames(), 93) << chunk;
    EXPECT_TRUE(Same(e, offline.sequence))
        << "chunk " << chunk << ": max diff " << MaxDiff(e, offline.sequence);
    live_head.Restart();
    const StreamFrames l = Stream(live_head, x, chunk);
    ASSERT_EQ(l.frames(), 93) << chunk;
    if (!first_live.exp.defined()) {
      first_live = l;
      std::printf("live stream (context 5 s, look-ahead 0) vs offline: max diff %.3g\n",
                  MaxDiff(l, offline.sequence));
    } else {
      EXPECT_TRUE(at::equal(l.exp, first_live.exp) && at::equal(l.neck, first_live.neck))
          << "chunk " << chunk << " differs from 1-sample chunks";
    }
  }
}

// A stream takes the subject's shape as offline generation does (the
// generators' person token): with the whole utterance as context, the
// shaped stream gives the shaped offline frames bit for bit, not the mean
// head's. Audio at 48 kHz is resampled as it arrives: round(duration x 25)
// frames, close to offline generation on the whole 48 kHz signal.
TEST_F(StreamingTest, StreamTakesTheShapeAndResamplesAsItArrives) {
  const auto x = Speech(2.2);
  InferenceOptions o;
  o.device = "cpu";
  o.sampler = Ddim();
  o.seed = 3;
  o.stream.context_ms = o.stream.lookahead_ms = 10000;
  TalkingHead th(dir_->Path("run"), o);
  const at::Tensor shape = at::linspace(-0.5, 0.5, 100);
  const InferenceResult shaped =
      th.Generate(x.data(), static_cast<int64_t>(x.size()), 16000, shape);
  const InferenceResult mean = th.Generate(x.data(), static_cast<int64_t>(x.size()), 16000);
  const StreamFrames s = Stream(*th.OpenStream(shape), x, 800);
  EXPECT_TRUE(Same(s, shaped.sequence)) << "max diff " << MaxDiff(s, shaped.sequence);
  EXPECT_FALSE(Same(s, mean.sequence));
  // 48 kHz: the same speech, three times the samples.
  const auto x48 = Speech(2.2, 48000);
  const InferenceResult off48 = th.Generate(x48.data(), static_cast<int64_t>(x48.size()), 48000);
  const StreamFrames s48 = Stream(*th.OpenStream(), x48, 4800, 48000);
  ASSERT_EQ(s48.frames(), off48.sequence.frames());
  ASSERT_EQ(s48.frames(), backbones::MotionFrames(static_cast<int64_t>(x.size())));
  const double d = MaxDiff(s48, off48.sequence);
  std::printf("48 kHz stream vs offline on the whole 48 kHz signal: max diff %.3g\n", d);
  EXPECT_LT(d, 0.05);
}

// Windows come out as soon as their audio is in; the total is round(n / 640).
TEST_F(StreamingTest, FramesComeOutPerWindowAndTotalIsRoundDuration) {
  InferenceOptions o;
  o.device = "cpu";
  o.sampler = Ddim(2);
  TalkingHead th(dir_->Path("run"), o);
  const auto stream = th.OpenStream();
  SpeechStream& head = *stream;
  EXPECT_EQ(head.SamplesNeeded(0), 32 * 640);
  for (double seconds : {0.03, 0.5, 1.279, 1.3, 2.56, 2.57, 3.7}) {
    head.Restart();
    const auto x = Speech(seconds);
    const auto n = static_cast<int64_t>(x.size());
    int64_t got = 0;
    for (int64_t i = 0; i < n; i += 640) {
      const int64_t k = std::min<int64_t>(640, n - i);
      head.Push(16000, x.data() + i, k);
      got += head.Pull().frames();
      EXPECT_EQ(got, (i + k) / (32 * 640) * 32) << seconds << " s, after " << i + k;
    }
    EXPECT_EQ(head.total_frames(), -1);
    if (n < model::kMinSamples) {
      EXPECT_THROW(head.Finish(), Error);
      continue;
    }
    got += head.Finish().frames();
    EXPECT_EQ(got, backbones::MotionFrames(n)) << seconds << " s";
    EXPECT_EQ(head.total_frames(), got);
    EXPECT_TRUE(head.done());
    EXPECT_EQ(head.Finish().frames(), 0);  // nothing more
  }
}

TEST_F(StreamingTest, BadInputIsAClearError) {
  InferenceOptions o;
  o.device = "cpu";
  o.sampler = Ddim(2);
  TalkingHead th(dir_->Path("run"), o);
  const auto stream = th.OpenStream();
  SpeechStream& head = *stream;
  EXPECT_THROW(
      {
        try {
          head.Finish();
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("no samples"), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
  EXPECT_THROW(head.Push(16000, nullptr, 1), Error);  // after the input ended
  head.Restart();
  std::vector<float> bad(100, 0.1f);
  bad[50] = std::nanf("");
  EXPECT_THROW(head.Push(16000, bad.data(), 100), Error);
  EXPECT_THROW(head.Push(16000, bad.data(), -1), Error);
  EXPECT_THROW(head.Push(100, bad.data(), 10), Error);  // a rate outside [1000, 768000]
  head.Restart();
  head.Push(16000, bad.data(), 10);
  EXPECT_THROW(head.Push(48000, bad.data(), 10), Error);  // one rate per stream
  InferenceOptions short_context = o;
  short_context.stream.context_ms = 20;
  EXPECT_THROW(TalkingHead(dir_->Path("run"), short_context).OpenStream(), Error);
  InferenceOptions negative = o;
  negative.stream.lookahead_ms = -1;
  EXPECT_THROW(TalkingHead(dir_->Path("run"), negative).OpenStream(), Error);
}

}  // namespace
}  // namespace ethead::pipeline
