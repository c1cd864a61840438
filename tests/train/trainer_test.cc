// The data pipeline and the training loop on a small generated folder of
// clips (tests/train/make_clips.py): windows and their sharding, the
// statistics, a short run that lowers its loss, and resume equality.
#include "ethead/train/trainer.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "common/tiny_run_config.h"
#include "ethead/core/error.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/io/checkpoint.h"

namespace ethead::train {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;
namespace fs = std::filesystem;

// One corpus for the whole suite.
class TrainTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir_->Path("train") + " 12 1 1.5 3.0")));
    ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir_->Path("val") + " 4 2 1.5 2.5")));
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static RunConfig TinyConfig() {
    RunConfig c = ethead::testing::TinyRunConfig();
    c.train.steps = 6;
    c.train.optimizer.warmup_steps = 2;
    c.train.optimizer.lr = 1e-3;
    c.train.log_every = 1;
    c.train.checkpoint_every = 3;
    c.train.validate_every = 1000;
    return c;
  }
  static TempDir* dir_;
};
TempDir* TrainTest::dir_ = nullptr;

std::vector<Json> ReadLog(const std::string& path) {
  std::vector<Json> out;
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line)) out.push_back(Json::parse(line));
  return out;
}

TEST_F(TrainTest, ClipsLoadWithFeaturesOfTheirLength) {
  model::SpeechFeatureConfig fc;
  fc.content = "mel";
  fc.emotion = "prosody";
  const model::SpeechFeaturizer feat(fc, "cpu");
  const auto clips = data::LoadClips(dir_->Path("train"), feat);
  ASSERT_EQ(clips.size(), 12u);
  for (const auto& c : clips) {
    EXPECT_EQ(c.content.size(0), c.frames()) << c.name;
    EXPECT_EQ(c.content.size(1), model::MelContentDim(model::SpeechFeatureConfig{}));
    EXPECT_EQ(c.emotion_features.size(1), model::kProsodyDim);
    EXPECT_FALSE(c.emotion.empty()) << c.name;  // RAVDESS names carry the emotion
  }
  // Statistics: the mean and (population) std of the face channels.
  const auto stats = data::ComputeMotionStats(clips, 1);
  std::vector<at::Tensor> jaw;
  for (const auto& c : clips) jaw.push_back(c.jaw.select(1, 0));
  const at::Tensor all = at::cat(jaw).to(at::kDouble);
  EXPECT_NEAR(stats.face_mean[50].item<double>(), all.mean().item<double>(), 1e-6);
  EXPECT_NEAR(stats.face_std[50].item<double>(), all.std(false).item<double>(), 1e-6);
  EXPECT_THROW(data::ListClips(dir_->Path("nothing")), Error);
}

TEST_F(TrainTest, WindowsCarryPrefixPaddingAndShardWithoutOverlap) {
  model::SpeechFeatureConfig fc;
  fc.content = "mel";
  fc.emotion = "prosody";
  const model::SpeechFeaturizer feat(fc, "cpu");
  const auto clips = data::LoadClips(dir_->Path("train"), feat);
  const auto stats = data::ComputeMotionStats(clips, 1);
  data::WindowSampler one(clips, stats, 1, 32, 4, 500, 7);
  data::WindowSampler r0(clips, stats, 1, 32, 4, 500, 7, 0, 2),
      r1(clips, stats, 1, 32, 4, 500, 7, 1, 2);
  for (int round = 0; round < 4; ++round) {  // crosses an epoch boundary (12 clips)
    const auto all = one.Next(8);
    const auto a = r0.Next(4), b = r1.Next(4);
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(all.names[2 * k], a.names[k]);
      EXPECT_EQ(all.names[2 * k + 1], b.names[k]);
      EXPECT_TRUE(at::equal(all.face[2 * k], a.face[k]));
      EXPECT_TRUE(at::equal(all.face_noise[2 * k + 1], b.face_noise[k]));
      EXPECT_EQ(all.timesteps[2 * k].item<int64_t>(), a.timesteps[k].item<int64_t>());
    }
    // The L slots' motion is the normalised ground truth of the same frames
    // (a first window's prefix aside).
    for (int64_t k = 0; k < all.face.size(0); ++k) {
      const int64_t from = all.first[k].item<bool>() ? 4 : 0;
      const at::Tensor real = all.padding[k].narrow(0, from, 36 - from).logical_not();
      const at::Tensor exp_norm =
          (all.exp[k].narrow(0, from, 36 - from) - stats.face_mean.narrow(0, 0, 50)) /
          stats.face_std.narrow(0, 0, 50);
      // float32 both: rtol about one float32 rounding unit.
      const at::Tensor rows = real.unsqueeze(1).expand({36 - from, 50});
      EXPECT_ALLCLOSE(all.face[k].narrow(0, from, 36 - from).narrow(1, 0, 50).masked_select(rows),
                      exp_norm.masked_select(rows), 1e-4, 1e-7);
      if (all.first[k].item<bool>())  // a first window's prefix is left to the learned start
        EXPECT_EQ(all.face[k].narrow(0, 0, 4).abs().sum().item<double>(), 0.0);
      EXPECT_FALSE(all.padding[k].narrow(0, 0, 4).any().item<bool>());
    }
    EXPECT_TRUE(all.timesteps.min().item<int64_t>() >= 1 &&
                all.timesteps.max().item<int64_t>() <= 500);
  }
  // Clips of 1.5-3 s (38-75 frames) give first windows and padded windows.
  data::WindowSampler s(clips, stats, 1, 32, 4, 500, 1);
  const auto many = s.Next(64);
  EXPECT_TRUE(many.first.any().item<bool>());
  EXPECT_FALSE(many.first.all().item<bool>());
  // The state resumes the stream.
  data::WindowSampler s2(clips, stats, 1, 32, 4, 500, 1);
  s2.SetState(s.State());
  const auto x = s.Next(3), y = s2.Next(3);
  EXPECT_EQ(x.names, y.names);
  EXPECT_TRUE(at::equal(x.head_noise, y.head_noise));
}

TEST_F(TrainTest, ShortRunLowersTheLossAndResumesBitForBit) {
  RunConfig c = TinyConfig();
  TrainOptions o;
  o.data = dir_->Path("train");
  o.val = dir_->Path("val");
  o.output = dir_->Path("run_a");
  c.train.steps = 40;
  c.train.checkpoint_every = 20;
  c.train.validate_every = 40;
  c.train.val_sampler.sampling_steps = 5;
  const RunResult full = Train(c, o);
  EXPECT_EQ(full.final_step, 40);
  const auto log = ReadLog(dir_->Path("run_a/log.jsonl"));
  std::vector<Json> train;
  bool val = false, baseline = false;
  for (const auto& r : log) {
    if (r["type"] == "train") train.push_back(r);
    val |= r["type"] == "val";
    baseline |= r["type"] == "baseline";
  }
  ASSERT_EQ(train.size(), 40u);
  EXPECT_TRUE(val && baseline);
  for (const char* term : {"base", "fm_vtx", "hm_pos", "total"}) {
    double early = 0, late = 0;
    for (int i = 0; i < 5; ++i) early += train[i]["loss"][term].get<double>();
    for (int i = 35; i < 40; ++i) late += train[i]["loss"][term].get<double>();
    EXPECT_LT(late, early) << term;
  }
  // Another run stops at step 20 (its checkpoint), then resumes to 40.
  o.output = dir_->Path("run_b");
  RunConfig half = c;
  half.train.steps = 20;
  Train(half, o);
  o.resume = true;
  const RunResult resumed = Train(c, o);
  EXPECT_EQ(resumed.start_step, 20);
  EXPECT_EQ(resumed.final_step, 40);
  const auto a = io::LoadCheckpoint(io::ResolveCheckpoint(dir_->Path("run_a")));
  const auto b = io::LoadCheckpoint(io::ResolveCheckpoint(dir_->Path("run_b")));
  ASSERT_EQ(a.model.size(), b.model.size());
  for (const auto& [k, v] : a.model) EXPECT_TRUE(at::equal(v, b.model.at(k))) << k;
  for (const auto& [k, v] : a.optimizer) EXPECT_TRUE(at::equal(v, b.optimizer.at(k))) << k;
  const auto log_b = ReadLog(dir_->Path("run_b/log.jsonl"));
  std::vector<Json> train_b;
  for (const auto& r : log_b)
    if (r["type"] == "train") train_b.push_back(r);
  ASSERT_EQ(train_b.size(), 40u);
  for (size_t i = 0; i < 40; ++i)
    EXPECT_EQ(train[i]["loss"]["total"], train_b[i]["loss"]["total"]) << "step " << i + 1;
  // A finished run is not overwritten by a fresh start.
  o.resume = false;
  EXPECT_THROW(Train(c, o), Error);
}

TEST_F(TrainTest, CheckpointRoundTripsTheModel) {
  RunConfig c = TinyConfig();
  c.train.steps = 2;
  TrainOptions o;
  o.data = dir_->Path("train");
  o.output = dir_->Path("run_c");
  Train(c, o);
  const std::string ck = io::ResolveCheckpoint(o.output);
  EXPECT_NE(ck.find("step_00000002"), std::string::npos);
  model::TalkingHeadModel m = model::TalkingHeadModel::Load(ck, c10::Device(c10::kCPU));
  const io::TensorMap saved = io::LoadCheckpoint(ck, false).model;
  const io::TensorMap now = m.Tensors();
  ASSERT_EQ(saved.size(), now.size());
  for (const auto& [k, v] : saved) EXPECT_TRUE(at::equal(v, now.at(k))) << k;
  EXPECT_THROW(io::ResolveCheckpoint(dir_->Path("train")), Error);
  EXPECT_THROW(model::TalkingHeadModel::Load(dir_->Path("missing"), c10::Device(c10::kCPU)), Error);
}

}  // namespace
}  // namespace ethead::train
