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

#include "common/test_util.h"
#include "ethead/audio/features.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/checkpoint.h"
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

// Saved as a checkpoint and loaded back: every parameter, buffer and
// statistic equal; a tensor map that does not fit is refused naming the
// file, the tensor and what is wrong.
TEST(TalkingHeadModel, CheckpointRoundTripIsExactAndMismatchesAreNamed) {
  const TalkingHeadModel m = TinyModel();
  testing::TempDir dir;
  io::Checkpoint ck;
  ck.model = m.Tensors();
  ck.config = {{"model", ToJson(m.config())}};
  io::SaveCheckpoint(dir / "ck", ck);
  const TalkingHeadModel back = TalkingHeadModel::Load(dir / "ck", c10::Device(c10::kCPU));
  const io::TensorMap a = m.Tensors(), b = back.Tensors();
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, t] : a) {
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(at::equal(t, b.at(name))) << name;
  }
  EXPECT_TRUE(a.count("stats.face_mean"));
  // One generator tensor of another shape, one missing.
  const std::string some = m.generator()->named_parameters().begin()->key();
  io::TensorMap bad = a;
  bad[some] = at::zeros({3, 3});
  TalkingHeadModel target = TinyModel();
  std::string e = ErrorOf([&] { target.LoadTensors(bad, "ck/model.safetensors"); });
  EXPECT_NE(e.find("ck/model.safetensors"), std::string::npos) << e;
  EXPECT_NE(e.find("1 shape mismatches: " + some + ": file (3, 3)"), std::string::npos) << e;
  bad = a;
  bad.erase(some);
  e = ErrorOf([&] { target.LoadTensors(bad, "ck/model.safetensors"); });
  EXPECT_NE(e.find("1 missing: " + some), std::string::npos) << e;
  // A checkpoint whose config builds another network.
  Json other = ck.config;
  other["model"]["face"]["width"] = 24;
  io::Checkpoint ck2 = ck;
  ck2.config = other;
  io::SaveCheckpoint(dir / "ck2", ck2);
  e = ErrorOf([&] { TalkingHeadModel::Load(dir / "ck2", c10::Device(c10::kCPU)); });
  EXPECT_NE(e.find("ck2/model.safetensors"), std::string::npos) << e;
  EXPECT_NE(e.find("shape mismatches"), std::string::npos) << e;
}

// Rodrigues' formula, written out: R = I + sin(a) K + (1 - cos(a)) K^2.
at::Tensor Rodrigues(const at::Tensor& r) {  // (T, 3) -> (T, 3, 3), float64
  const int64_t t = r.size(0);
  at::Tensor out = at::empty({t, 3, 3}, at::kDouble);
  for (int64_t i = 0; i < t; ++i) {
    const double x = r[i][0].item<double>(), y = r[i][1].item<double>(), z = r[i][2].item<double>();
    const double a = std::sqrt(x * x + y * y + z * z);
    const double kx = x / a, ky = y / a, kz = z / a;
    const double k[3][3] = {{0, -kz, ky}, {kz, 0, -kx}, {-ky, kx, 0}};
    for (int p = 0; p < 3; ++p)
      for (int q = 0; q < 3; ++q) {
        double k2 = 0;
        for (int j = 0; j < 3; ++j) k2 += k[p][j] * k[j][q];
        out[i][p][q] = (p == q ? 1.0 : 0.0) + std::sin(a) * k[p][q] + (1 - std::cos(a)) * k2;
      }
  }
  return out;
}

// The network's normalised outputs -> FLAME parameters: the face
// de-normalised (expression, then the jaw's pitch with yaw and roll zero),
// the head's 6D (the first two columns of its matrix, Zhou et al. 2019)
// de-normalised and back to axis-angle.
TEST(TalkingHeadModel, ToFlameDenormalisesAndInvertsTheSixD) {
  TalkingHeadConfig c = TinyModel().config();
  at::manual_seed(4);
  const at::Tensor fm = at::randn({51}), fs = at::rand({51}) + 0.5;
  const at::Tensor hm = at::randn({6}) * 0.1, hs = at::rand({6}) + 0.5;
  MotionStats s{fm, fs, hm, hs, at::zeros({6}), at::ones({6}), at::zeros({5}), at::ones({5})};
  const TalkingHeadModel m(c, s);
  const at::Tensor rot = at::randn({5, 3}).to(at::kDouble) * 0.3;  // axis-angle, radians
  const at::Tensor mat = Rodrigues(rot);
  const at::Tensor six = at::cat({mat.select(-1, 0), mat.select(-1, 1)}, -1).to(at::kFloat);
  const at::Tensor face = at::randn({5, 51});
  const FlameMotion f = m.ToFlame(face.unsqueeze(0), ((six - hm) / hs).unsqueeze(0));
  const at::Tensor physical = face * fs + fm;
  EXPECT_TRUE(at::allclose(f.exp[0], physical.narrow(1, 0, 50), 1e-5, 1e-6));
  EXPECT_TRUE(at::allclose(f.jaw[0].select(1, 0), physical.select(1, 50), 1e-5, 1e-6));
  EXPECT_EQ(f.jaw[0].narrow(1, 1, 2).abs().max().item<float>(), 0.0f);
  EXPECT_TRUE(at::allclose(f.neck[0].to(at::kDouble), rot, 1e-4, 1e-5)) << f.neck[0] << "\n" << rot;
}

// The featurizer a model makes is the one its config names, checked against
// the widths the generators were built for.
TEST(TalkingHeadModel, FeaturizerFollowsTheConfigAndItsWidths) {
  TalkingHeadModel narrow = TinyModel();  // built for 6 + 5 wide features
  const std::string e = ErrorOf([&] { narrow.MakeFeaturizer("cpu"); });
  EXPECT_NE(e.find("6 + 5 + 0 wide"), std::string::npos) << e;
  TalkingHeadConfig c = narrow.config();
  const SpeechFeaturizer direct(c.features, "cpu");
  c.SetFeatureDims(direct.content_dim(), direct.emotion_dim());
  MotionStats s{at::zeros({51}),
                at::ones({51}),
                at::zeros({6}),
                at::ones({6}),
                at::zeros({direct.content_dim()}),
                at::ones({direct.content_dim()}),
                at::zeros({direct.emotion_dim()}),
                at::ones({direct.emotion_dim()})};
  const TalkingHeadModel m(c, s);
  const auto featurizer = m.MakeFeaturizer("cpu");
  EXPECT_EQ(featurizer->content_dim(), MelContentDim(c.features));
  const std::vector<float> x = Tone(16000);
  const SpeechFeatureFrames ours = featurizer->Compute(x.data(), 16000);
  const SpeechFeatureFrames ref = direct.Compute(x.data(), 16000);
  EXPECT_EQ(ours.content.size(0), 25);  // round(1 s x 25 fps)
  EXPECT_TRUE(at::equal(ours.content, ref.content));
  EXPECT_TRUE(at::equal(ours.emotion, ref.emotion));
}

// Sampling: a seed gives the same sequence, another seed another one; a
// model with input enhancement refuses inputs without it.
TEST(SampleSequences, SeedsDecideTheNoiseAndEnhancementIsRequired) {
  c10::InferenceMode guard;
  TalkingHeadModel m = TinyModel();
  at::manual_seed(2);
  const UtteranceInputs u{at::randn({19, 6}), at::randn({19, 5}), at::zeros({100})};
  diffusion::SamplerConfig ddpm;  // all 20 steps, fresh noise each step
  diffusion::SampleOptions a, b;
  a.row_seeds = {7};
  b.row_seeds = {8};
  const auto x = m.SampleSequences({u}, ddpm, a), y = m.SampleSequences({u}, ddpm, a),
             z = m.SampleSequences({u}, ddpm, b);
  EXPECT_TRUE(at::equal(x[0].exp, y[0].exp) && at::equal(x[0].neck, y[0].neck));
  EXPECT_FALSE(at::allclose(x[0].exp, z[0].exp));
  TalkingHeadConfig c = m.config();
  c.SetFeatureDims(6, 5, 3);
  MotionStats s = m.stats();
  s.enhancement_mean = at::zeros({3});
  s.enhancement_std = at::ones({3});
  TalkingHeadModel enhanced(c, s);
  enhanced.generator()->eval();
  const std::string e = ErrorOf([&] { enhanced.SampleSequences({u}, ddpm, a); });
  EXPECT_NE(e.find("needs enhancement features (T, 3)"), std::string::npos) << e;
  UtteranceInputs with = u;
  with.enhancement = at::randn({19, 3});
  EXPECT_EQ(enhanced.SampleSequences({with}, ddpm, a)[0].exp.size(0), 19);
}

}  // namespace
}  // namespace ethead::model
