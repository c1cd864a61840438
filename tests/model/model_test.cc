// The model layer: the speech front end's frame grid, the utterance checks,
// the config's single owners of window / prefix / timesteps, and the one
// batched sampling path.
#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "ethead/audio/features.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/model/speech_features.h"
#include "ethead/model/talking_head_model.h"

namespace ethead::model {
namespace {

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

std::vector<float> Tone(int64_t n) {
  std::vector<float> x(n);
  for (int64_t i = 0; i < n; ++i)
    x[i] = static_cast<float>(0.3 * std::sin(2 * M_PI * 180.0 * i / 16000.0) *
                              (1.0 + 0.5 * std::sin(2 * M_PI * 3.0 * i / 16000.0)));
  return x;
}

TEST(Utterance, ChecksLengthAndFiniteness) {
  const std::vector<float> ok(kMinSamples, 0.1f);
  EXPECT_NO_THROW(CheckUtterance(ok.data(), kMinSamples, "clip"));
  const std::string short_msg =
      ErrorOf([&] { CheckUtterance(ok.data(), kMinSamples - 1, "clip"); });
  EXPECT_NE(short_msg.find("clip"), std::string::npos) << short_msg;
  EXPECT_NE(short_msg.find("too short"), std::string::npos) << short_msg;
  std::vector<float> bad(1000, 0.1f);
  bad[500] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(ErrorOf([&] { CheckUtterance(bad.data(), 1000, "clip"); }).find("non-finite"),
            std::string::npos);
}

TEST(SpeechFeatures, TheMelStackFollowsTheFrontEndsHop) {
  SpeechFeatureConfig c;
  c.content = "mel";
  c.emotion = "prosody";
  EXPECT_EQ(c.mel_stack(), 4);  // 16000 / 160 / 25
  EXPECT_EQ(MelContentDim(c), 4 * 128);
  c.front_end.mel.hop_length = 320;
  c.front_end.mel.n_mels = 40;
  c.Validate();
  EXPECT_EQ(c.mel_stack(), 2);
  const SpeechFeaturizer f(c, "cpu");
  EXPECT_EQ(f.content_dim(), 2 * 40);
  // Row t of the content holds the front end's frames round(t · 50 / 25) − 1 + k, k = 0, 1
  // (clamped), as the featurizer documents: check against the front end run on its own.
  const std::vector<float> x = Tone(16000);
  const SpeechFeatureFrames out = f.Compute(x.data(), static_cast<int64_t>(x.size()));
  ASSERT_EQ(out.content.size(0), 25);
  const audio::Features ref = audio::FeatureExtractor(c.front_end).Compute(x);
  ASSERT_DOUBLE_EQ(ref.frame_rate, 50.0);
  for (int64_t t = 0; t < 25; ++t)
    for (int64_t k = 0; k < 2; ++k) {
      const int64_t row =
          std::clamp<int64_t>(std::llround(t * 50.0 / 25.0) - 1 + k, 0, ref.mel.rows - 1);
      for (int64_t b = 0; b < 40; ++b)
        ASSERT_EQ(out.content[t][k * 40 + b].item<float>(), ref.mel(row, b)) << t << " " << k;
    }
  // A hop that does not divide the motion frame rounds: 16000 / 240 / 25 = 2.67 -> 3.
  c.front_end.mel.hop_length = 240;
  c.Validate();
  EXPECT_EQ(c.mel_stack(), 3);
  // Fewer than one front-end frame per motion frame is refused, naming the key.
  c.front_end.mel.hop_length = 1600;
  EXPECT_NE(ErrorOf([&] { c.Validate(); }).find("front_end.mel.hop_length"), std::string::npos);
  c.front_end.mel.hop_length = 160;
  c.front_end.mel.sample_rate = 8000;
  c.front_end.f0.max_hz = 400;
  c.front_end.mel.f_max = 4000;
  const std::string rate_msg = ErrorOf([&] { c.Validate(); });
  EXPECT_NE(rate_msg.find("front_end.mel.sample_rate"), std::string::npos) << rate_msg;
}

TEST(TalkingHeadConfig, WindowPrefixAndTimestepsAreStatedOnce) {
  TalkingHeadConfig c =
      FromJson<TalkingHeadConfig>(ParseJson(R"({"window": 16, "prefix": 2, "jaw_dims": 3,
                    "schedule": {"num_timesteps": 100}})",
                                            "test"));
  for (const auto& d : {c.FaceDenoiser(), c.HeadDenoiser()}) {
    EXPECT_EQ(d.window, 16);
    EXPECT_EQ(d.prefix, 2);
    EXPECT_EQ(d.num_timesteps, 100);
    EXPECT_EQ(d.shape_dim, 100);
  }
  EXPECT_EQ(c.FaceDenoiser().motion_dim, 53);
  EXPECT_EQ(c.HeadDenoiser().motion_dim, 6);
  EXPECT_EQ(c.HeadDenoiser().cond_motion_dim, 53);
  const Json j = ToJson(c);
  EXPECT_FALSE(j["face"].contains("window"));
  EXPECT_FALSE(j["head"].contains("num_timesteps"));
  EXPECT_FALSE(j["face"].contains("motion_dim"));
  const std::string err = ErrorOf(
      [] { FromJson<TalkingHeadConfig>(ParseJson(R"({"face": {"window": 16}})", "test")); });
  EXPECT_NE(err.find("window"), std::string::npos) << err;
  EXPECT_NE(ErrorOf([] {
              FromJson<TalkingHeadConfig>(ParseJson(R"({"prefix": 40})", "t"));
            }).find("prefix"),
            std::string::npos);
}

TalkingHeadModel TinyModel() {
  TalkingHeadConfig c;
  c.features.content = "mel";
  c.features.emotion = "prosody";
  c.window = 8;
  c.prefix = 2;
  c.schedule.num_timesteps = 20;
  for (auto* d : {&c.face, &c.head}) {
    d->width = 16;
    d->layers = 1;
    d->heads = 2;
    d->ff_mult = 2;
    d->dropout = 0;
  }
  c.SetFeatureDims(6, 5);
  MotionStats s{at::zeros({51}), at::ones({51}), at::zeros({6}), at::ones({6}),
                at::zeros({6}),  at::ones({6}),  at::zeros({5}), at::ones({5})};
  at::manual_seed(0);
  TalkingHeadModel m(c, s);
  m.generator()->eval();
  return m;
}

TEST(SampleSequences, TrimsEachUtteranceAndIgnoresItsBatchmates) {
  c10::InferenceMode guard;
  TalkingHeadModel m = TinyModel();
  at::manual_seed(1);
  std::vector<UtteranceInputs> batch = {{at::randn({11, 6}), at::randn({11, 5}), at::zeros({100})},
                                        {at::randn({27, 6}), at::randn({27, 5}), at::randn({100})}};
  diffusion::SamplerConfig ddim;
  ddim.kind = "ddim";
  ddim.sampling_steps = 3;
  diffusion::SampleOptions so;
  so.row_seeds = {5, 6};
  const auto both = m.SampleSequences(batch, ddim, so);
  ASSERT_EQ(both.size(), 2u);
  EXPECT_EQ(both[0].exp.sizes(), (at::IntArrayRef{11, 50}));
  EXPECT_EQ(both[1].neck.sizes(), (at::IntArrayRef{27, 3}));
  EXPECT_EQ(both[1].jaw.sizes(), (at::IntArrayRef{27, 3}));
  EXPECT_TRUE(at::equal(both[1].shape, batch[1].shape));
  EXPECT_EQ(both[0].fps, 25.0);
  // jaw_dims 1: the jaw's yaw and roll are zero.
  EXPECT_EQ(both[0].jaw.narrow(1, 1, 2).abs().max().item<float>(), 0.0f);
  // Deterministic DDIM with one seed per row: utterance 0 sampled alone (no
  // padding, its own length) is the same as in the batch, padded to 27.
  diffusion::SampleOptions alone;
  alone.row_seeds = {5};
  const auto one = m.SampleSequences({batch[0]}, ddim, alone);
  EXPECT_TRUE(at::allclose(one[0].exp, both[0].exp, 1e-5, 1e-6));
  EXPECT_TRUE(at::allclose(one[0].neck, both[0].neck, 1e-5, 1e-6));
  EXPECT_THROW(m.SampleSequences({}, ddim, so), Error);
}

}  // namespace
}  // namespace ethead::model
