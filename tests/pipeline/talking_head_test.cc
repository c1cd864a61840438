// The inference facade on a briefly trained tiny model: lengths, batching,
// resampling, and the errors a user meets.
#include "ethead/pipeline/talking_head.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/test_util.h"
#include "ethead/audio/decode.h"
#include "ethead/core/error.h"
#include "ethead/train/trainer.h"

namespace ethead::pipeline {
namespace {

using ethead::testing::RunPython;
using ethead::testing::TempDir;

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    std::string log;
    ASSERT_EQ(RunPython("train/make_clips.py", dir_->Path("data") + " 6 5 1.0 3.2", &log), 0)
        << log;
    train::RunConfig c;
    c.model.features.content = "mel";
    c.model.features.emotion = "prosody";
    for (auto* d : {&c.model.face, &c.model.head}) {
      d->width = 32;
      d->layers = 1;
      d->heads = 2;
      d->ff_mult = 2;
    }
    c.train.steps = 3;
    c.train.batch = 4;
    c.train.device = "cpu";
    train::TrainOptions o;
    o.data = dir_->Path("data");
    o.output = dir_->Path("run");
    train::Train(c, o);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static InferenceOptions Ddim() {
    InferenceOptions o;
    o.device = "cpu";
    o.sampler.kind = "ddim";
    o.sampler.steps = 4;
    return o;
  }
  static std::vector<float> Tone(double seconds, double rate) {
    std::vector<float> x(static_cast<size_t>(std::llround(seconds * rate)));
    for (size_t i = 0; i < x.size(); ++i)
      x[i] = 0.3f * static_cast<float>(std::sin(2 * M_PI * 180.0 * i / rate) *
                                       (0.6 + 0.4 * std::sin(2 * M_PI * 3.0 * i / rate)));
    return x;
  }
  static TempDir* dir_;
};
TempDir* PipelineTest::dir_ = nullptr;

TEST_F(PipelineTest, LengthsAreRoundDurationTimesFps) {
  TalkingHead head(dir_->Path("run"), Ddim());
  for (double s : {0.03, 0.5, 1.279, 1.3, 2.0, 3.7}) {
    const auto x = Tone(s, 16000);
    const auto r = head.Generate(x.data(), static_cast<int64_t>(x.size()), 16000);
    const int64_t expected = static_cast<int64_t>(std::floor(x.size() / 16000.0 * 25 + 0.5));
    EXPECT_EQ(r.sequence.frames(), expected) << s << " s";
    EXPECT_EQ(r.sequence.jaw.size(0), expected);
    EXPECT_EQ(r.sequence.neck.sizes(), (std::vector<int64_t>{expected, 3}));
    EXPECT_TRUE(at::isfinite(r.sequence.exp).all().item<bool>());
  }
  // Other sample rates are resampled to 16 kHz first.
  const auto x = Tone(2.0, 44100);
  EXPECT_EQ(head.Generate(x.data(), static_cast<int64_t>(x.size()), 44100).sequence.frames(), 50);
}

TEST_F(PipelineTest, BatchedEqualsOneByOneWithDdim) {
  TalkingHead one(dir_->Path("run"), Ddim());
  InferenceOptions o = Ddim();
  o.batch = 3;
  TalkingHead batched(dir_->Path("run"), o);
  std::vector<Utterance> utts;
  for (double s : {1.1, 2.9, 0.7, 2.0}) utts.push_back({Tone(s, 16000), {}});
  const auto many = batched.GenerateBatch(utts);
  ASSERT_EQ(many.size(), utts.size());
  for (size_t i = 0; i < utts.size(); ++i) {
    // Utterance i of a call uses seed + i: the single call gets that seed.
    InferenceOptions oi = Ddim();
    oi.seed = i;
    TalkingHead single(dir_->Path("run"), oi);
    const auto r = single.GenerateBatch({utts[i]}).front();
    EXPECT_TRUE(at::allclose(r.sequence.exp, many[i].sequence.exp, 1e-4, 1e-5)) << i;
    EXPECT_TRUE(at::allclose(r.sequence.neck, many[i].sequence.neck, 1e-4, 1e-5)) << i;
  }
  (void)one;
}

TEST_F(PipelineTest, VerticesAndShapeFollowTheOptions) {
  InferenceOptions o = Ddim();
  o.vertices = true;
  TalkingHead head(dir_->Path("run"), o);
  const auto x = Tone(1.0, 16000);
  const at::Tensor shape = at::full({100}, 0.5);
  const auto r = head.Generate(x.data(), static_cast<int64_t>(x.size()), 16000, shape);
  EXPECT_EQ(r.vertices.sizes(), (std::vector<int64_t>{25, 5023, 3}));
  EXPECT_TRUE(at::equal(r.sequence.shape, shape));
}

TEST_F(PipelineTest, ErrorsNameTheProblem) {
  auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { TalkingHead(dir_->Path("nope"), Ddim()); }).find("does not exist"),
            std::string::npos);
  EXPECT_NE(message([&] { TalkingHead(dir_->Path("data"), Ddim()); }).find("checkpoint"),
            std::string::npos);
  // A checkpoint whose config.json no longer matches its weights.
  const std::string ck = train::ResolveCheckpoint(dir_->Path("run"));
  TempDir other;
  std::filesystem::copy(ck, other.Path("ck"), std::filesystem::copy_options::recursive);
  Json j = LoadJsonFile(other.Path("ck/config.json"));
  j["model"]["face"]["width"] = 48;
  j["model"]["head"]["width"] = 48;
  std::ofstream(other.Path("ck/config.json")) << j.dump();
  EXPECT_NE(message([&] { TalkingHead(other.Path("ck"), Ddim()); }).find("has shape"),
            std::string::npos);
  TalkingHead head(dir_->Path("run"), Ddim());
  const std::vector<float> tiny(100, 0.1f);
  EXPECT_NE(message([&] { head.Generate(tiny.data(), 100, 16000); }).find("too short"),
            std::string::npos);
  EXPECT_NE(message([&] { head.GenerateFile(dir_->Path("missing.wav")); }).find("missing.wav"),
            std::string::npos);
  InferenceOptions bad = Ddim();
  bad.precision = "fp8";
  EXPECT_NE(message([&] { TalkingHead(dir_->Path("run"), bad); }).find("precision"),
            std::string::npos);
}

}  // namespace
}  // namespace ethead::pipeline
