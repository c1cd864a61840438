// The full ETHead on top of the baseline generators: the MASE input
// enhancement (AdaLN against a torch reference), L_emo (gradients reach the
// generators, not the frozen encoders), "emotion none", disabling each
// feature reproduces the baseline bit for bit, the checkpoint carries its
// encoder, the bad inputs, and `ethead ablate` on a two-row table.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "common/tiny_run_config.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/random.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/npy.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/train/ablate.h"
#include "ethead/train/trainer.h"

namespace ethead::train {
namespace {

using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;
namespace fs = std::filesystem;

mase::MaseConfig TinyMase(int64_t width) {
  mase::MaseConfig c =
      FromJson<mase::MaseConfig>(LoadJsonFile(SourcePath("configs/mase_tiny.json"))["model"]);
  c.width = width;
  return c;
}

latent::LatentConfig TinyLatent(int64_t speech_dim) {
  latent::LatentConfig c;
  c.window = 32;
  c.width = 32;
  c.depth = 1;
  c.heads = 2;
  c.speech_dim = speech_dim;
  return c;
}

// A latent "run": one checkpoint folder in train-latent's format, random
// weights, trained (so it says) against the export `mase_dir`.
void WriteLatent(const std::string& dir, const std::string& mase_dir, uint64_t seed) {
  SeedEverything(seed);
  latent::LatentSpace space(TinyLatent(32), mase::EncoderFingerprint(mase_dir));
  io::Checkpoint ck;
  ck.model = space.State();
  ck.config = {{"model", ToJson(space.config())},
               {"encoder", {{"fingerprint", space.encoder_fingerprint()}, {"dir", mase_dir}}}};
  io::SaveCheckpoint(dir, ck);
}

class EtheadTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir_->Path("train") + " 8 1 1.5 2.5")));
    ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir_->Path("val") + " 4 2 1.5 2.0")));
    SeedEverything(1);
    mase::SpeechEncoder(TinyMase(32)).Save(dir_->Path("mase"));
    SeedEverything(2);
    mase::SpeechEncoder(TinyMase(32)).Save(dir_->Path("mase_other"));  // same width, other weights
    SeedEverything(3);
    mase::SpeechEncoder(TinyMase(48)).Save(dir_->Path("mase48"));
    WriteLatent(dir_->Path("latent"), dir_->Path("mase"), 4);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static RunConfig Baseline() {
    RunConfig c = ethead::testing::TinyRunConfig();
    c.train.steps = 3;
    c.train.optimizer.warmup_steps = 1;
    c.train.optimizer.lr = 1e-3;
    c.train.log_every = 1;
    c.train.checkpoint_every = 3;
    c.train.validate_every = 1000;
    return c;
  }
  static RunConfig Full() {
    RunConfig c = Baseline();
    c.model.features.enhancement = "mase";
    c.model.features.mase_encoder = dir_->Path("mase");
    c.output_supervision.latent = dir_->Path("latent");
    c.output_supervision.lambda_emo = 0.5;
    return c;
  }
  static io::TensorMap TrainTensors(const RunConfig& c, const std::string& name) {
    TrainOptions o;
    o.data = dir_->Path("train");
    o.output = dir_->Path(name);
    const RunResult r = Train(c, o);
    return io::LoadCheckpoint(r.checkpoint, false).model;
  }
  static TempDir* dir_;
};
TempDir* EtheadTest::dir_ = nullptr;

// Generator parameters and buffers, the stored encoder and statistics aside.
void ExpectSameGenerators(const io::TensorMap& a, const io::TensorMap& b) {
  int64_t compared = 0;
  for (const auto& [name, t] : a) {
    if (name.rfind("stats.", 0) == 0 || name.rfind(model::kMaseEncoderPrefix, 0) == 0) continue;
    ASSERT_TRUE(b.count(name)) << name;
    EXPECT_TRUE(at::equal(t, b.at(name))) << name;
    ++compared;
  }
  for (const auto& [name, t] : b)
    if (name.rfind("stats.", 0) != 0 && name.rfind(model::kMaseEncoderPrefix, 0) != 0)
      EXPECT_TRUE(a.count(name)) << name;
  EXPECT_GT(compared, 20);
}

TEST_F(EtheadTest, EnhancementAdaLnMatchesTorchReference) {
  diffusion::DenoiserConfig dc;
  dc.motion_dim = 51;
  dc.content_dim = 8;
  dc.emotion_dim = 5;
  dc.enhancement_dim = 3;
  dc.width = 16;
  dc.layers = 1;
  dc.heads = 2;
  dc.window = 6;
  dc.prefix = 2;
  dc.num_timesteps = 10;
  diffusion::Denoiser net(dc);
  net->eval();
  // Non-zero modulations (both AdaLNs start at zero).
  {
    at::NoGradGuard g;
    for (auto* n : {&net->enhancement_norm, &net->emotion_norm}) {
      (*n)->proj->weight.normal_(0, 0.5);
      (*n)->proj->bias.normal_(0, 0.5);
    }
  }
  diffusion::DenoiserInputs in;
  in.content = at::randn({2, 8, 8});
  in.emotion = at::randn({2, 8, 5}) * 2 + 1;
  in.enhancement = at::randn({2, 8, 3});
  in.shape = at::randn({2, 100});
  const at::Tensor e_mod = net->enhancement_norm(in.emotion, in.enhancement).detach();
  const diffusion::DenoiserCondition c = net->Condition(in);
  TempDir t;
  io::WriteNpz(t / "in.npz",
               {{"emotion", in.emotion},
                {"enh", in.enhancement},
                {"w_enh", net->enhancement_norm->proj->weight.detach()},
                {"b_enh", net->enhancement_norm->proj->bias.detach()},
                {"w_emo", net->emotion_norm->proj->weight.detach()},
                {"b_emo", net->emotion_norm->proj->bias.detach()},
                {"eps", at::scalar_tensor(net->enhancement_norm->options.eps(), at::kDouble)}});
  ASSERT_TRUE(
      Succeeded(RunPython("ethead/adaln_reference.py", (t / "in.npz") + " " + (t / "out.npz"))));
  const io::TensorMap ref = io::ReadNpz(t / "out.npz");
  EXPECT_ALLCLOSE(e_mod, ref.at("emotion_mod"), 1e-5, 1e-5);
  EXPECT_ALLCLOSE(c.emotion_scale.detach(), ref.at("scale"), 1e-5, 1e-5);
  EXPECT_ALLCLOSE(c.emotion_shift.detach(), ref.at("shift"), 1e-5, 1e-5);
  // Without the enhancement the emotion reaches the decoder's AdaLN as is.
  in.enhancement = at::Tensor();
  EXPECT_THROW(net->Condition(in), Error);
}

TEST_F(EtheadTest, GradientsOfLemoAndEnhancementReachTheGeneratorsOnly) {
  RunConfig c = Full();
  c.model.SetFeatureDims(model::MelContentDim(c.model.features), model::kProsodyDim, 32);
  model::MotionStats stats{at::rand({51}),      at::rand({51}) + 0.5, at::rand({6}),
                           at::rand({6}) + 0.5, at::zeros({512}),     at::ones({512}),
                           at::zeros({19}),     at::ones({19})};
  stats.enhancement_mean = at::zeros({32});
  stats.enhancement_std = at::ones({32});
  SeedEverything(5);
  model::TalkingHeadModel m(c.model, stats);
  auto& gen = m.generator();
  {
    at::NoGradGuard g;  // a trained emotion AdaLN (zero at the start)
    gen->face->emotion_norm->proj->weight.normal_(0, 0.1);
  }
  const latent::LatentSpace space = latent::LatentSpace::Load(dir_->Path("latent"), c10::kCPU);
  const int64_t b = 3, l = 36;
  auto inputs = [&](diffusion::Denoiser& net) {
    diffusion::DenoiserInputs in;
    in.motion = at::randn({b, l, net->config.motion_dim});
    in.timesteps = at::full({b}, 7, at::kLong);
    in.shape = at::randn({b, 100});
    in.content = at::randn({b, l, net->config.content_dim});
    in.emotion = at::randn({b, l, 19});
    in.enhancement = at::randn({b, l, 32});
    return in;
  };
  diffusion::DenoiserInputs hin = inputs(gen->head);
  hin.cond_motion = at::randn({b, l, 51});
  const at::Tensor face = gen->face(inputs(gen->face)), head = gen->head(hin);
  const at::Tensor mase = at::randn({b, l, 32});
  const at::Tensor loss = EmoSupervisionLoss(space, m.stats(), face, head, mase, 32);
  ASSERT_EQ(loss.dim(), 0);
  // L_emo of the de-normalised last 32 frames, by the latent space itself.
  const at::Tensor direct =
      space.EmoLoss(mase.narrow(1, 4, 32), face.narrow(1, 4, 32) * stats.face_std + stats.face_mean,
                    head.narrow(1, 4, 32) * stats.head_std + stats.head_mean);
  EXPECT_NEAR(loss.item<double>(), direct.item<double>(), 1e-6);
  EXPECT_GT(loss.item<double>(), 0.0);
  EXPECT_LT(loss.item<double>(), 4.0);
  loss.backward();
  for (auto* net : {&gen->face, &gen->head}) {
    double total = 0;
    for (const auto& p : (*net)->named_parameters()) {
      if (p.value().grad().defined()) total += p.value().grad().abs().sum().item<double>();
    }
    EXPECT_GT(total, 0.0);
  }
  // The enhancement AdaLN gets gradient (the face's emotion AdaLN is non-zero).
  ASSERT_TRUE(gen->face->enhancement_norm->proj->weight.grad().defined());
  EXPECT_GT(gen->face->enhancement_norm->proj->weight.grad().abs().sum().item<double>(), 0.0);
  // The frozen encoders: no parameter requires or received a gradient.
  for (const auto& [name, t] : space.State()) {
    EXPECT_FALSE(t.requires_grad()) << name;
    EXPECT_FALSE(t.grad().defined()) << name;
  }
  EXPECT_FALSE(mase.requires_grad());
}

TEST_F(EtheadTest, DisabledFeaturesReproduceTheBaselineBitForBit) {
  const io::TensorMap base = TrainTensors(Baseline(), "base");
  // The encoder and the latent space named, enhancement off, lambda_emo 0.
  RunConfig off = Full();
  off.model.features.enhancement = "none";
  off.output_supervision.lambda_emo = 0;
  const io::TensorMap a = TrainTensors(off, "off");
  ExpectSameGenerators(base, a);
  // Enhancement alone off (L_emo on) and L_emo alone off (enhancement on) differ.
  RunConfig no_enh = Full();
  no_enh.model.features.enhancement = "none";
  const io::TensorMap b = TrainTensors(no_enh, "no_enh");
  int64_t differ = 0;
  for (const auto& [name, x] : base)
    if (name.rfind("stats.", 0) != 0 && b.count(name) && !at::equal(x, b.at(name))) ++differ;
  EXPECT_GT(differ, 10);  // L_emo moved the generators' weights
  // The same seed twice: the same weights (the check above can fail).
  ExpectSameGenerators(b, TrainTensors(no_enh, "no_enh2"));
}

TEST_F(EtheadTest, FullModelCheckpointCarriesItsEncoderAndSamplesAlone) {
  // A copy of the export that is deleted after training: inference must not need it.
  fs::copy(dir_->Path("mase"), dir_->Path("mase_copy"), fs::copy_options::recursive);
  RunConfig c = Full();
  c.model.features.mase_encoder = dir_->Path("mase_copy");
  const io::TensorMap t = TrainTensors(c, "full");
  int64_t encoder_tensors = 0;
  for (const auto& [name, x] : t) encoder_tensors += name.rfind("mase.", 0) == 0;
  EXPECT_EQ(encoder_tensors,
            static_cast<int64_t>(mase::SpeechEncoder::Load(dir_->Path("mase")).State().size()));
  EXPECT_TRUE(t.count("stats.enhancement_mean"));
  const auto log = io::ListCheckpoints(dir_->Path("full"));
  ASSERT_FALSE(log.empty());
  // The log has the L_emo term and the ground truth's level.
  std::ifstream f(dir_->Path("full") + "/log.jsonl");
  std::string line, last;
  while (std::getline(f, line)) last = line;
  const Json rec = Json::parse(last);
  ASSERT_TRUE(rec["loss"].contains("emo")) << last;
  EXPECT_TRUE(rec["loss"].contains("ref_emo"));
  fs::remove_all(dir_->Path("mase_copy"));
  model::TalkingHeadModel m = model::TalkingHeadModel::Load(log.back().second, c10::kCPU);
  ASSERT_TRUE(m.mase_encoder());
  const auto feat = m.MakeFeaturizer("cpu");
  // Its encoder equals the export's (same weights: same features).
  const mase::SpeechEncoder orig = mase::SpeechEncoder::Load(dir_->Path("mase"));
  std::vector<float> audio(16000);
  for (size_t i = 0; i < audio.size(); ++i) audio[i] = 0.3f * std::sin(0.05f * i);
  const model::SpeechFeatureFrames fr = feat->Compute(audio.data(), 16000);
  EXPECT_TRUE(at::equal(fr.enhancement, orig.Encode(audio)));
  EXPECT_EQ(m.mase_encoder()->device(), c10::Device(c10::kCPU));
  // The encoder runs where the model (or a folder's featurizer) is asked to run:
  // a GPU model's MASE features are a GPU encoder's, back on the CPU, equal to
  // the CPU's within float rounding. CUDA builds with a GPU only.
  model::SpeechFeatureConfig folder = c.model.features;
  folder.mase_encoder = dir_->Path("mase");
  EXPECT_EQ(model::SpeechFeaturizer(folder, "cpu").mase_encoder()->device(),
            c10::Device(c10::kCPU));
  if (CudaDeviceCount() > 0) {
    const c10::Device gpu(c10::kCUDA, 0);
    const model::TalkingHeadModel g = model::TalkingHeadModel::Load(log.back().second, gpu);
    EXPECT_EQ(g.mase_encoder()->device(), gpu);
    const model::SpeechFeatureFrames gfr = g.MakeFeaturizer("cuda:0")->Compute(audio.data(), 16000);
    EXPECT_TRUE(gfr.enhancement.device().is_cpu());
    EXPECT_ALLCLOSE(gfr.enhancement, fr.enhancement, 1e-4, 1e-4);
    EXPECT_EQ(model::SpeechFeaturizer(folder, "cuda:0").mase_encoder()->device(), gpu);
  }
  c10::InferenceMode guard;
  const model::MotionStats st = m.stats();
  model::UtteranceInputs u{st.NormaliseContent(fr.content), st.NormaliseEmotion(fr.emotion),
                           at::zeros({100}), st.NormaliseEnhancement(fr.enhancement)};
  diffusion::SamplerConfig s;
  s.kind = "ddim";
  s.sampling_steps = 2;
  const auto seqs = m.SampleSequences({u}, s, {});
  EXPECT_EQ(seqs[0].exp.size(0), 25);
  EXPECT_TRUE(at::isfinite(seqs[0].exp).all().item<bool>());
}

TEST_F(EtheadTest, EmotionNoneTrainsWithoutAnEmotionSource) {
  RunConfig c = Baseline();
  c.model.features.emotion = "none";
  const io::TensorMap t = TrainTensors(c, "wavlm_alone");
  EXPECT_EQ(t.at("stats.emotion_mean").numel(), 0);
  EXPECT_EQ(t.at("face.emotion_norm.proj.weight").size(1), 1);
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}

TEST_F(EtheadTest, BadInputsNameTheFileAndTheKey) {
  // L_emo without a latent run, without an encoder.
  Json j = ToJson(Full());
  j["output_supervision"]["latent"] = "";
  std::string e = ErrorOf([&] { FromJson<RunConfig>(j); });
  EXPECT_NE(e.find("latent"), std::string::npos) << e;
  EXPECT_NE(e.find("lambda_emo"), std::string::npos) << e;
  j = ToJson(Full());
  j["model"]["features"]["mase_encoder"] = "";
  j["model"]["features"]["enhancement"] = "none";
  e = ErrorOf([&] { FromJson<RunConfig>(j); });
  EXPECT_NE(e.find("model.features.mase_encoder"), std::string::npos) << e;
  // A latent space trained against another encoder of the same width.
  RunConfig c = Full();
  c.model.features.mase_encoder = dir_->Path("mase_other");
  e = ErrorOf([&] { TrainTensors(c, "bad_fp"); });
  EXPECT_NE(e.find(dir_->Path("mase_other") + "/model.safetensors"), std::string::npos) << e;
  EXPECT_NE(e.find("trained against"), std::string::npos) << e;
  // A MASE export of another width.
  c.model.features.mase_encoder = dir_->Path("mase48");
  e = ErrorOf([&] { TrainTensors(c, "bad_width"); });
  EXPECT_NE(e.find(dir_->Path("mase48") + "/config.json"), std::string::npos) << e;
  EXPECT_NE(e.find("width"), std::string::npos) << e;
  // Enhancement "mase" without an encoder; enhancement with emotion "none".
  model::SpeechFeatureConfig f;
  f.content = "mel";
  f.emotion = "prosody";
  f.enhancement = "mase";
  e = ErrorOf([&] { f.Validate(); });
  EXPECT_NE(e.find("mase_encoder"), std::string::npos) << e;
  f.enhancement = "f0";
  f.emotion = "none";
  e = ErrorOf([&] { f.Validate(); });
  EXPECT_NE(e.find("enhancement"), std::string::npos) << e;
  // A resumed run whose export was replaced by another of the same path.
  RunConfig full = Full();
  full.output_supervision.lambda_emo = 0;
  full.output_supervision.latent = "";
  fs::copy(dir_->Path("mase"), dir_->Path("mase_swap"), fs::copy_options::recursive);
  full.model.features.mase_encoder = dir_->Path("mase_swap");
  TrainTensors(full, "swap");
  fs::remove_all(dir_->Path("mase_swap"));
  fs::copy(dir_->Path("mase48"), dir_->Path("mase_swap"), fs::copy_options::recursive);
  full.train.steps = 4;
  TrainOptions o;
  o.data = dir_->Path("train");
  o.output = dir_->Path("swap");
  o.resume = true;
  e = ErrorOf([&] { Train(full, o); });
  EXPECT_NE(e.find(dir_->Path("mase_swap") + "/model.safetensors"), std::string::npos) << e;
}

TEST_F(EtheadTest, AblateRunsATableResumesAndRefusesBadArguments) {
  // A two-row table of the baseline and the F0 modulation (no MASE stage).
  const std::string tables = dir_->Path("tables");
  fs::create_directories(tables + "/t");
  const std::string gen = SourcePath("configs/talking_head_tiny.json");
  auto row = [&](const std::string& label, const std::vector<std::string>& set) {
    return Json{{"label", label},
                {"paper", "ab1.wo_both"},
                {"generator", {{"config", gen}, {"tiny", gen}, {"set", set}}}};
  };
  const std::vector<std::string> small = {"train.steps=2", "train.batch=2",
                                          "train.val_sampler.sampling_steps=2",
                                          "train.checkpoint_every=2", "train.log_every=1"};
  std::vector<std::string> f0 = small;
  f0.push_back("model.features.enhancement=f0");
  std::ofstream(tables + "/t/base.json") << row("base", small).dump();
  std::ofstream(tables + "/t/f0.json") << row("F0 mod.", f0).dump();
  std::ofstream(tables + "/ab1.json") << Json{
      {"table", "ab1"},
      {"caption", "test"},
      {"paper", SourcePath("configs/ablations/paper_ravdess.json")},
      {"rows",
       {{{"section", "lower"}, {"row", "t/base.json"}},
        {{"section", "lower"},
         {"row", "t/f0.json"}}}}}.dump();
  AblateOptions o;
  o.table = "ab1";
  o.tables = tables;
  o.data = dir_->Path("train");
  o.val = dir_->Path("val");
  o.test = dir_->Path("val");
  o.output = dir_->Path("ablate");
  o.seeds = 2;
  o.tiny = true;
  const Json t = RunAblation(o);
  ASSERT_EQ(t["rows"].size(), 2u);
  for (const auto& r : t["rows"]) {
    EXPECT_EQ(r["metrics"]["lve"]["values"].size(), 2u);
    EXPECT_TRUE(r["paper"].contains("lve"));
    EXPECT_GT(r["metrics"]["face_ratio"]["mean"].get<double>(), 0.0);
  }
  EXPECT_EQ(t["rows"][1]["sources"]["enhancement"], "f0");
  EXPECT_TRUE(fs::exists(dir_->Path("ablate") + "/table.md"));
  // A second call reuses every finished run: the same table, no run touched.
  std::map<std::string, fs::file_time_type> before;
  for (const auto& d : fs::directory_iterator(dir_->Path("ablate") + "/runs"))
    if (fs::exists(d.path() / "done.json"))
      before[d.path()] = fs::last_write_time(d.path() / "done.json");
  EXPECT_EQ(before.size(), 4u);
  const Json t2 = RunAblation(o);
  EXPECT_EQ(t2["rows"], t["rows"]);
  for (const auto& [p, when] : before)
    EXPECT_EQ(fs::last_write_time(fs::path(p) / "done.json"), when);
  // Bad arguments: refused before any work.
  AblateOptions bad = o;
  bad.table = "ab2";
  EXPECT_NE(ErrorOf([&] { RunAblation(bad); }).find("ab2"), std::string::npos);
  bad = o;
  bad.set = {"train.steps=3"};
  EXPECT_NE(ErrorOf([&] { RunAblation(bad); }).find("generator."), std::string::npos);
  bad = o;
  bad.test = dir_->Path("nothing");
  EXPECT_NE(ErrorOf([&] { RunAblation(bad); }).find("--test"), std::string::npos);
  // The real ab1 table pre-trains MASE: without --av it is refused.
  bad = o;
  bad.tables = SourcePath("configs/ablations");
  bad.output = dir_->Path("ablate_real");
  const std::string e = ErrorOf([&] { RunAblation(bad); });
  EXPECT_NE(e.find("--av"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(dir_->Path("ablate_real")));
}

TEST_F(EtheadTest, AblateUsesTheFilesAsReadAtTheStart) {
  // A one-row table whose row and generator config are rewritten (to
  // 5 steps, then to garbage) while the generators train: the run must use the
  // files as read at the start, and inputs.json keeps that copy.
  const std::string tables = dir_->Path("snap");
  fs::create_directories(tables + "/t");
  fs::copy_file(SourcePath("configs/talking_head_tiny.json"), tables + "/t/gen.json");
  const Json row = {{"label", "base"},
                    {"paper", "ab1.wo_both"},
                    {"generator",
                     {{"config", "gen.json"},
                      {"set",
                       {"train.steps=2", "train.batch=2", "train.val_sampler.sampling_steps=2",
                        "train.checkpoint_every=2", "train.log_every=1"}}}}};
  std::ofstream(tables + "/t/base.json") << row.dump();
  std::ofstream(tables + "/snap.json")
      << Json{{"table", "snap"},
              {"caption", "test"},
              {"rows", {{{"section", "lower"}, {"row", "t/base.json"}}}}}
             .dump();
  AblateOptions o;
  o.table = tables + "/snap.json";
  o.data = dir_->Path("train");
  o.val = dir_->Path("val");
  o.test = dir_->Path("val");
  o.output = dir_->Path("ablate_snap");
  o.seeds = 1;
  int calls = 0;
  o.before_stage = [&](const std::string& stage) {
    EXPECT_EQ(stage, "generator");
    ++calls;
    Json changed = row;
    changed["generator"]["set"][0] = "train.steps=5";
    std::ofstream(tables + "/t/base.json") << changed.dump();
    std::ofstream(tables + "/t/gen.json") << "{ not json";
  };
  const Json t = RunAblation(o);
  EXPECT_EQ(calls, 1);
  ASSERT_EQ(t["rows"].size(), 1u);
  int64_t steps = -1;
  for (const auto& d : fs::directory_iterator(dir_->Path("ablate_snap") + "/runs"))
    if (d.path().filename().string().rfind("gen-", 0) == 0)
      steps = LoadJsonFile((d.path() / "config.json").string())["train"]["steps"].get<int64_t>();
  EXPECT_EQ(steps, 2);
  const Json inputs = LoadJsonFile(dir_->Path("ablate_snap") + "/inputs.json");
  const std::string gen = (fs::path(tables) / "t/gen.json").lexically_normal().string();
  ASSERT_TRUE(inputs.contains(gen)) << inputs.dump();
  EXPECT_EQ(inputs[gen], LoadJsonFile(SourcePath("configs/talking_head_tiny.json")));
  EXPECT_EQ(inputs[(fs::path(tables) / "t/base.json").lexically_normal().string()], row);
}

}  // namespace
}  // namespace ethead::train
