// Parity of WavLM and emotion2vec with their reference implementations (HF
// transformers' WavLMModel; the official FunASR emotion2vec code), on the
// random-weight fixtures written by make_fixtures.py, plus loading errors,
// frame alignment and the fine-tuning switches.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/autograd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "../../src/backbones/weights_util.h"
#include "common/test_util.h"
#include "ethead/backbones/align.h"
#include "ethead/backbones/embed.h"
#include "ethead/backbones/emotion2vec.h"
#include "ethead/backbones/wavlm.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"
#include "ethead/io/safetensors.h"

namespace fs = std::filesystem;
using namespace ethead;
using namespace ethead::backbones;

namespace {

using ethead::testing::RunCommand;
using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kFixtures = std::string(ETHEAD_SOURCE_DIR) + "/tests/backbones/fixtures/";

// float32 against the float32 reference implementations: |a - e| <= kAtol +
// kRtol |e|, kRtol about one float32 rounding unit.
constexpr double kAtol = 1e-4, kRtol = 1e-7;

template <typename Fn>
std::string ErrorOf(Fn&& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void CheckWavLM(const std::string& name) {
  WavLM model = LoadWavLM(kFixtures + name + ".safetensors");
  io::TensorMap ref = io::ReadNpz(kFixtures + name + ".npz");
  at::Tensor audio = ref.at("audio");
  at::Tensor expected = ref.at("hidden_states");  // (L + 1, B, T, C)
  WavLMOutput out;
  {
    torch::InferenceMode guard;
    out = model->forward(audio);
  }
  ASSERT_EQ(static_cast<int64_t>(out.hidden_states.size()), expected.size(0));
  ASSERT_EQ(out.last().size(1), model->options.NumFrames(audio.size(1)));
  for (size_t i = 0; i < out.hidden_states.size(); ++i) {
    EXPECT_ALLCLOSE(out.hidden_states[i], expected[i], kAtol, kRtol)
        << name << " hidden state " << i;
    EXPECT_GT(expected[i].abs().max().item<double>(), 0.1);  // a real signal, not zeros
  }
  EXPECT_ALLCLOSE(out.extract_features, ref.at("extract_features"), kAtol, kRtol) << name;
  EXPECT_ALLCLOSE(out.last_hidden_state, ref.at("last_hidden_state"), kAtol, kRtol) << name;
}

}  // namespace

TEST(WavLM, MatchesHFGroupNormPostLN) { CheckWavLM("wavlm_group_postln"); }

TEST(WavLM, MatchesHFLayerNormPreLN) { CheckWavLM("wavlm_layer_preln"); }

TEST(Emotion2vec, MatchesOfficialModel) {
  Emotion2vec model = LoadEmotion2vec(kFixtures + "emotion2vec_tiny.safetensors");
  io::TensorMap ref = io::ReadNpz(kFixtures + "emotion2vec_tiny.npz");
  at::Tensor audio = ref.at("audio");
  at::Tensor expected = ref.at("hidden_states");  // (depth + 1, B, T, C)
  Emotion2vecOutput out;
  {
    torch::InferenceMode guard;
    out = model->forward(audio);
  }
  ASSERT_EQ(static_cast<int64_t>(out.hidden_states.size()), expected.size(0));
  for (size_t i = 0; i < out.hidden_states.size(); ++i)
    EXPECT_ALLCLOSE(out.hidden_states[i], expected[i], kAtol, kRtol) << "hidden state " << i;
  EXPECT_ALLCLOSE(out.frames(), ref.at("x"), kAtol, kRtol);
  EXPECT_ALLCLOSE(out.utterance(), ref.at("utterance"), kAtol, kRtol);
  EXPECT_EQ(out.frames().size(1), model->options.NumFrames(audio.size(1)));
}

TEST(Emotion2vec, AlibiSlopesFollowTheReferenceRule) {
  // Powers of two: geometric from 2^(-8/n). 12 heads: the 8-head slopes, then
  // every other slope of the 16-head set (the reference's interleaving).
  auto s8 = AlibiSlopes(8), s16 = AlibiSlopes(16), s12 = AlibiSlopes(12);
  for (int i = 0; i < 8; ++i) EXPECT_DOUBLE_EQ(s8[i], std::pow(2.0, -(i + 1.0)));
  ASSERT_EQ(s12.size(), 12u);
  for (int i = 0; i < 8; ++i) EXPECT_DOUBLE_EQ(s12[i], s8[i]);
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(s12[8 + i], s16[2 * i]);
}

TEST(Backbones, WrongModelIsNamed) {
  std::string e = ErrorOf([] { LoadWavLM(kFixtures + "emotion2vec_tiny.safetensors"); });
  EXPECT_NE(e.find("holds no WavLM weights"), std::string::npos) << e;
  EXPECT_NE(e.find("emotion2vec"), std::string::npos) << e;
  e = ErrorOf([] { LoadEmotion2vec(kFixtures + "wavlm_group_postln.safetensors"); });
  EXPECT_NE(e.find("holds no emotion2vec weights"), std::string::npos) << e;
  EXPECT_NE(e.find("WavLM"), std::string::npos) << e;
}

TEST(Backbones, TruncatedFileIsNamed) {
  const TempDir tmp;
  const std::string& dir = tmp.path();
  const std::string src = kFixtures + "wavlm_group_postln.safetensors";
  const std::string dst = dir + "/wavlm_group_postln.safetensors";
  fs::copy_file(kFixtures + "wavlm_group_postln.json", dir + "/wavlm_group_postln.json");
  std::ifstream in(src, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(dst, std::ios::binary).write(bytes.data(), bytes.size() / 2);
  std::string e = ErrorOf([&] { LoadWavLM(dst); });
  EXPECT_FALSE(e.empty());
  EXPECT_NE(e.find(dst), std::string::npos) << e;
}

TEST(Backbones, MismatchesAreAllListed) {
  const TempDir tmp;
  const std::string& dir = tmp.path();
  io::TensorMap t = io::LoadSafeTensors(kFixtures + "emotion2vec_tiny.safetensors");
  for (auto& [k, v] : t) v = v.clone();
  t.erase("blocks.1.mlp.fc1.bias");
  t["blocks.0.attn.proj.weight"] = at::zeros({3, 3});
  t["blocks.0.surprise"] = at::zeros({2});
  io::SaveSafeTensors(dir + "/m.safetensors", t);
  std::string e = ErrorOf(
      [&] { LoadEmotion2vec(dir + "/m.safetensors", kFixtures + "emotion2vec_tiny.yaml"); });
  EXPECT_NE(e.find("1 missing: blocks.1.mlp.fc1.bias"), std::string::npos) << e;
  EXPECT_NE(e.find("1 unexpected: blocks.0.surprise"), std::string::npos) << e;
  EXPECT_NE(e.find("blocks.0.attn.proj.weight: file (3, 3), model (48, 48)"), std::string::npos)
      << e;
}

TEST(Backbones, MissingConfigIsNamed) {
  const TempDir tmp;
  const std::string& dir = tmp.path();
  fs::copy_file(kFixtures + "wavlm_layer_preln.safetensors", dir + "/w.safetensors");
  std::string e = ErrorOf([&] { LoadWavLM(dir + "/w.safetensors"); });
  EXPECT_NE(e.find("no configuration found"), std::string::npos) << e;
  EXPECT_NE(e.find("config.json"), std::string::npos) << e;
}

TEST(Backbones, AudioShorterThanReceptiveField) {
  WavLM wavlm = LoadWavLM(kFixtures + "wavlm_group_postln.safetensors");
  Emotion2vec e2v = LoadEmotion2vec(kFixtures + "emotion2vec_tiny.safetensors");
  EXPECT_EQ(wavlm->options.ReceptiveField(), 400);
  EXPECT_EQ(e2v->options.ReceptiveField(), 400);
  torch::InferenceMode guard;
  std::string e = ErrorOf([&] { wavlm->forward(at::zeros({1, 399})); });
  EXPECT_NE(e.find("399 samples is shorter than the receptive field of 400"), std::string::npos)
      << e;
  e = ErrorOf([&] { e2v->forward(at::zeros({1, 399})); });
  EXPECT_NE(e.find("shorter than the receptive field of 400"), std::string::npos) << e;
  // Exactly the receptive field gives one frame; the HF count floor((S-400)/320)+1 in general.
  EXPECT_EQ(wavlm->forward(at::randn({1, 400})).last().size(1), 1);
  EXPECT_EQ(e2v->forward(at::randn({1, 400})).frames().size(1), 1);
  for (int64_t s : {400, 719, 720, 16000, 16399, 160000})
    EXPECT_EQ(wavlm->options.NumFrames(s), (s - 400) / 320 + 1) << s;
}

TEST(Align, MotionFramesAreExactForAnyDuration) {
  EXPECT_EQ(MotionFrames(16000), 25);
  EXPECT_EQ(MotionFrames(160000), 250);
  EXPECT_EQ(MotionFrames(8000 + 320), 13);           // 0.52 s -> 13
  EXPECT_EQ(MotionFrames(16000 / 25 * 7 + 319), 7);  // 7.4985 frames rounds down
  EXPECT_EQ(MotionFrames(16000 / 50 * 3), 2);        // 1.5 frames: halves round away from zero
  for (int64_t s = 400; s < 40000; s += 997) {
    const double frames = s / 16000.0 * 25.0;
    const int64_t n = MotionFrames(s);
    EXPECT_LE(std::abs(n - frames), 0.5) << s;
  }
}

TEST(Align, LinearAlignCornersInterpolation) {
  at::Tensor x = at::randn({2, 49, 5}, at::kDouble);
  const int64_t n = 25;
  at::Tensor y = ResampleFrames(x, n);
  ASSERT_EQ(y.sizes(), (at::IntArrayRef{2, n, 5}));
  auto xa = x.accessor<double, 3>();
  auto ya = y.accessor<double, 3>();
  for (int64_t b = 0; b < 2; ++b)
    for (int64_t i = 0; i < n; ++i) {
      double pos = i * (49.0 - 1) / (n - 1);  // align_corners: ends map to ends
      int64_t lo = static_cast<int64_t>(std::floor(pos));
      int64_t hi = std::min<int64_t>(lo + 1, 48);
      double w = pos - lo;
      for (int64_t c = 0; c < 5; ++c)
        EXPECT_NEAR(ya[b][i][c], (1 - w) * xa[b][lo][c] + w * xa[b][hi][c], 1e-12);
    }
  // Any duration: the WavLM frame count of the clip becomes round(duration * 25).
  for (int64_t s : {400, 1234, 16000, 33333, 160000}) {
    const int64_t t = (s - 400) / 320 + 1;
    at::Tensor f = AlignToMotion(at::randn({1, t, 3}), s);
    EXPECT_EQ(f.size(1), std::max<int64_t>(1, MotionFrames(s))) << s;
  }
  EXPECT_EQ(ResampleFrames(at::ones({1, 1, 4}), 6).size(1), 6);
  // One output frame: the first input frame (align_corners' scale is 0).
  EXPECT_TRUE(at::equal(ResampleFrames(x, 1), x.narrow(1, 0, 1)));
}

// The backward of the resampling (fine-tuned backbones train through it):
// input frame i receives (1 - w_j) g_j from every output frame j with lo_j = i
// and w_j g_j from every one with lo_j + 1 = i, written from the formula.
TEST(Align, ResamplingGradientAndHalfPrecision) {
  const int64_t t = 72, n = 36, c = 3;
  at::Tensor x = at::randn({2, t, c}, at::kDouble).requires_grad_(true);
  at::Tensor g = at::randn({2, n, c}, at::kDouble);
  (ResampleFrames(x, n) * g).sum().backward();
  at::Tensor expected = at::zeros({2, t, c}, at::kDouble);
  auto ea = expected.accessor<double, 3>();
  auto ga = g.accessor<double, 3>();
  for (int64_t j = 0; j < n; ++j) {
    const double pos = j * (t - 1.0) / (n - 1);
    const int64_t lo = static_cast<int64_t>(std::floor(pos)), hi = std::min<int64_t>(lo + 1, t - 1);
    const double w = pos - lo;
    for (int64_t b = 0; b < 2; ++b)
      for (int64_t k = 0; k < c; ++k) {
        ea[b][lo][k] += (1 - w) * ga[b][j][k];
        ea[b][hi][k] += w * ga[b][j][k];
      }
  }
  EXPECT_TRUE(at::allclose(x.grad(), expected, 1e-12, 1e-12));
  // bfloat16 in, bfloat16 out, computed in float: within bfloat16's rounding.
  at::Tensor xb = at::randn({1, t, c}).to(at::kBFloat16);
  at::Tensor yb = ResampleFrames(xb, n);
  EXPECT_EQ(yb.scalar_type(), at::kBFloat16);
  EXPECT_TRUE(at::allclose(yb.to(at::kFloat), ResampleFrames(xb.to(at::kFloat), n), 0, 1e-2));
}

TEST(FineTune, FreezeWavLMFeatureExtractor) {
  WavLM model = LoadWavLM(kFixtures + "wavlm_group_postln.safetensors");
  model->train();
  model->FreezeFeatureExtractor(true);
  for (auto& p : model->named_parameters())
    EXPECT_EQ(p.value().requires_grad(), p.key().rfind("feature_extractor.", 0) != 0) << p.key();
  at::Tensor loss = model->forward(at::randn({1, 4000})).last().pow(2).mean();
  loss.backward();
  for (auto& p : model->named_parameters()) {
    const bool frozen = p.key().rfind("feature_extractor.", 0) == 0;
    EXPECT_EQ(p.value().grad().defined(), !frozen) << p.key();
  }
  model->FreezeFeatureExtractor(false);
  for (auto& p : model->parameters()) EXPECT_TRUE(p.requires_grad());
}

TEST(FineTune, TrainOnlyLastEmotion2vecBlocks) {
  Emotion2vec model = LoadEmotion2vec(kFixtures + "emotion2vec_tiny.safetensors");
  model->train();
  model->TrainOnlyLastBlocks(1);  // depth 3: blocks.2 only
  at::Tensor loss = model->forward(at::randn({1, 4000})).frames().pow(2).mean();
  loss.backward();
  int trained = 0;
  for (auto& p : model->named_parameters()) {
    const bool train = p.key().rfind("blocks.2.", 0) == 0;
    EXPECT_EQ(p.value().requires_grad(), train) << p.key();
    EXPECT_EQ(p.value().grad().defined(), train) << p.key();
    trained += train;
  }
  EXPECT_EQ(trained, 12);
  model->TrainOnlyLastBlocks(3);
  for (auto& p : model->parameters()) EXPECT_TRUE(p.requires_grad());
}

TEST(Backbones, ConvertedOfficialCheckpointsLoad) {
  // scripts/convert_weights.py on checkpoints written the way the originals are
  // (a torch.save'd state dict + config.json; a dict with `model` and `cfg`),
  // then loaded here with the config.json it writes.
  const TempDir tmp;
  const std::string& dir = tmp.path();
  ASSERT_TRUE(Succeeded(RunPython("backbones/convert_weights_test.py", "--make-originals " + dir)));
  const std::string conv =
      std::string(ETHEAD_PYTHON) + " " + SourcePath("scripts/convert_weights.py");
  ASSERT_TRUE(
      Succeeded(RunCommand(conv + " --model wavlm " + dir + "/wavlm " + dir + "/wavlm_out")));
  ASSERT_TRUE(Succeeded(RunCommand(conv + " --model emotion2vec " + dir + "/e2v/model.pt " + dir +
                                   "/e2v_out/model.safetensors")));
  {
    WavLM model = LoadWavLM(dir + "/wavlm_out/model.safetensors");
    io::TensorMap ref = io::ReadNpz(kFixtures + "wavlm_group_postln.npz");
    torch::InferenceMode guard;
    auto out = model->forward(ref.at("audio"));
    EXPECT_ALLCLOSE(out.last(), ref.at("last_hidden_state"), kAtol, kRtol);
  }
  {
    Emotion2vec model = LoadEmotion2vec(dir + "/e2v_out/model.safetensors");
    io::TensorMap ref = io::ReadNpz(kFixtures + "emotion2vec_tiny.npz");
    torch::InferenceMode guard;
    auto out = model->forward(ref.at("audio"));
    EXPECT_ALLCLOSE(out.frames(), ref.at("x"), kAtol, kRtol);
  }
}

TEST(Embed, LayersRatesAndErrors) {
  io::TensorMap ref = io::ReadNpz(kFixtures + "wavlm_layer_preln.npz");
  at::Tensor audio = ref.at("audio")[0].contiguous();
  const int64_t n = audio.size(0);
  EmbedOptions o;
  o.model = "wavlm";
  o.weights = kFixtures + "wavlm_layer_preln.safetensors";
  o.device = "cpu";
  io::TensorMap last = Embedder(o).Embed(audio.data_ptr<float>(), n);
  EXPECT_ALLCLOSE(last.at("features"), ref.at("last_hidden_state")[0], kAtol, kRtol);
  EXPECT_DOUBLE_EQ(last.at("frame_rate").item<double>(), 50.0);
  o.layer = "all";
  io::TensorMap all = Embedder(o).Embed(audio.data_ptr<float>(), n);
  EXPECT_ALLCLOSE(all.at("features"), ref.at("hidden_states").select(1, 0), kAtol, kRtol);
  o.layer = "1";
  o.fps = 25;
  io::TensorMap one = Embedder(o).Embed(audio.data_ptr<float>(), n);
  EXPECT_EQ(one.at("features").size(0), MotionFrames(n));
  EXPECT_ALLCLOSE(one.at("features"),
                  ResampleFrames(ref.at("hidden_states")[1].narrow(0, 0, 1), MotionFrames(n))[0],
                  kAtol, kRtol);
  o.layer = "4";
  std::string e = ErrorOf([&] { Embedder{o}; });
  EXPECT_NE(e.find("--layer 4 is out of range"), std::string::npos) << e;
  o.layer = "first";
  e = ErrorOf([&] { Embedder{o}; });
  EXPECT_NE(e.find("--layer must be"), std::string::npos) << e;

  io::TensorMap eref = io::ReadNpz(kFixtures + "emotion2vec_tiny.npz");
  EmbedOptions eo;
  eo.model = "emotion2vec";
  eo.weights = kFixtures + "emotion2vec_tiny.safetensors";
  eo.device = "cpu";
  at::Tensor a = eref.at("audio")[1].contiguous();
  io::TensorMap r = Embedder(eo).Embed(a.data_ptr<float>(), a.size(0));
  EXPECT_ALLCLOSE(r.at("features"), eref.at("x")[1], kAtol, kRtol);
  EXPECT_ALLCLOSE(r.at("utterance"), eref.at("utterance")[1], kAtol, kRtol);
}

TEST(Config, YamlReaderAgreesWithPyYAML) {
  // The model_conf of the fixture's config.yaml, read by our reader and by
  // PyYAML (numbers PyYAML leaves as strings, like 1e-05, compared as numbers).
  const std::string yaml = kFixtures + "emotion2vec_tiny.yaml";
  const TempDir tmp;
  const std::string& dir = tmp.path();
  ASSERT_TRUE(Succeeded(
      RunCommand(std::string(ETHEAD_PYTHON) +
                 " -c \"import yaml, json, sys; json.dump(yaml.safe_load(open(sys.argv[1])),"
                 " open(sys.argv[2], 'w'))\" " +
                 yaml + " " + dir + "/py.json")));
  Json py = LoadJsonFile(dir + "/py.json");
  Json ours = ethead::backbones::detail::LoadConfigFile(yaml);
  std::function<void(const Json&, const Json&, const std::string&)> same =
      [&](const Json& a, const Json& b, const std::string& path) {
        if (a.is_object()) {
          ASSERT_TRUE(b.is_object()) << path;
          EXPECT_EQ(a.size(), b.size()) << path;
          for (auto it = a.begin(); it != a.end(); ++it) {
            ASSERT_TRUE(b.contains(it.key())) << path << "." << it.key();
            same(it.value(), b.at(it.key()), path + "." + it.key());
          }
        } else if (a.is_number() && b.is_string()) {
          EXPECT_DOUBLE_EQ(a.get<double>(), std::stod(b.get<std::string>())) << path;
        } else if (a.is_number()) {
          EXPECT_DOUBLE_EQ(a.get<double>(), b.get<double>()) << path;
        } else {
          EXPECT_EQ(a, b) << path;
        }
      };
  same(ours, py, "");
  Emotion2vecConfig c = Emotion2vecConfig::FromModelConf(ours, yaml);
  EXPECT_EQ(c.embed_dim, py["model_conf"]["embed_dim"].get<int64_t>());
  EXPECT_EQ(c.ConvLayers().size(), 7u);
}

TEST(Backbones, Bfloat16RunsCloseToFloat32) {
  // bf16 is a speed option (no parity promise): outputs keep bf16 and stay
  // within bf16's precision of the fp32 reference states.
  io::TensorMap wref = io::ReadNpz(kFixtures + "wavlm_group_postln.npz");
  io::TensorMap eref = io::ReadNpz(kFixtures + "emotion2vec_tiny.npz");
  WavLM wavlm = LoadWavLM(kFixtures + "wavlm_group_postln.safetensors");
  Emotion2vec e2v = LoadEmotion2vec(kFixtures + "emotion2vec_tiny.safetensors");
  wavlm->to(at::kBFloat16);
  e2v->to(at::kBFloat16);
  torch::InferenceMode guard;
  at::Tensor w = wavlm->forward(wref.at("audio")).last();
  at::Tensor e = e2v->forward(eref.at("audio")).frames();
  EXPECT_EQ(w.scalar_type(), at::kBFloat16);
  EXPECT_EQ(e.scalar_type(), at::kBFloat16);
  auto rel = [](const at::Tensor& a, const at::Tensor& b) {
    return ((a.to(at::kFloat) - b).norm() / b.norm()).item<double>();
  };
  EXPECT_LT(rel(w, wref.at("last_hidden_state")), 0.05);
  EXPECT_LT(rel(e, eref.at("x")), 0.05);
}
