// MASE's config, blocks and losses against independent references: the config
// files' JSON round trip and validation messages; the ViT block, the fusion,
// the DINO head, DINO's loss and centre, L_reg, the sin-cos table and the EMA
// momentum against tests/mase/mase_reference.py (torch, from the formulas);
// the patch embeddings against the convolutions they compute; the EMA update
// against its formula.
#include "ethead/mase/modules.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"
#include "ethead/mase/config.h"
#include "ethead/mase/losses.h"
#include "ethead/nn/vit.h"

namespace ethead::mase {
namespace {

using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

void AddState(io::TensorMap& m, const std::string& prefix, const torch::nn::Module& mod) {
  for (const auto& p : mod.named_parameters()) m[prefix + p.key()] = p.value().detach();
  for (const auto& b : mod.named_buffers()) m[prefix + b.key()] = b.value().detach();
}

MaseConfig Tiny() { return LoadMaseModelConfig(SourcePath("configs/mase_tiny.json")); }

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(MaseConfig, FilesRoundTripAndGeometry) {
  for (const char* name : {"configs/mase.json", "configs/mase_tiny.json"}) {
    const MaseConfig c = LoadMaseModelConfig(SourcePath(name));
    const Json j = LoadJsonFile(SourcePath(name))["model"];
    EXPECT_EQ(ToJson(c), j) << name << " lists every key, with the values the struct reads";
    EXPECT_EQ(ToJson(FromJson<MaseConfig>(ToJson(c))), ToJson(c)) << name;
  }
  const MaseConfig paper = LoadMaseModelConfig(SourcePath("configs/mase.json"));
  EXPECT_EQ(paper.MelFrames(), 256);
  EXPECT_EQ(paper.AudioTokens(), 128);
  EXPECT_EQ(paper.VisualTokens(), 784);
  EXPECT_EQ(paper.AudioMasked(), 77);  // round(0.6 * 128)
  const MaseConfig tiny = Tiny();
  EXPECT_EQ(tiny.AudioTokens(), 64);
  EXPECT_EQ(tiny.VisualTokens(), 32);
  EXPECT_EQ(tiny.PlaceholderTokens(), 8);
}

TEST(MaseConfig, ValidateNamesKeyAndValue) {
  const std::string file = SourcePath("configs/mase_tiny.json");
  struct Case {
    const char* set;
    const char* expected;
  } cases[] = {
      {"model.audio.patch_time=24", "audio.patch_time = 24"},
      {"model.audio.patch_freq=48", "audio.patch_freq = 48"},
      {"model.audio.heads=3", "audio.heads = 3"},
      {"model.fusion.heads=5", "fusion.heads = 5"},
      {"model.visual.tubelet_frames=5", "visual.tubelet_frames = 5"},
      {"model.visual.patch_size=12", "visual.patch_size = 12"},
      {"model.masking.audio_mask_ratio=1.5", "masking.audio_mask_ratio = 1.5"},
      {"model.masking.audio_masking=\"salient\"", "masking.audio_masking = salient"},
      {"model.masking.visual_masking=\"tube\"", "masking.visual_masking = tube"},
      {"model.distillation.modality_dropout=-0.1", "distillation.modality_dropout = -0.1"},
      {"model.audio.mel_mean=1.0", "audio.mel_std"},
  };
  for (const auto& c : cases) {
    const std::string e = ErrorOf([&] { LoadMaseModelConfig(file, {c.set}); });
    EXPECT_NE(e.find(c.expected), std::string::npos) << c.set << " -> " << e;
    EXPECT_NE(e.find("mase_tiny.json"), std::string::npos) << e;
  }
  EXPECT_NE(ErrorOf([&] { LoadMaseModelConfig(file, {"model.audio.bogus=1"}); }).find("bogus"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { LoadMaseModelConfig(file, {"train.steps=1"}); }).find("model"),
            std::string::npos);
}

// float32 against float32 torch.
constexpr double kAtol = 2e-5, kRtol = 1e-5;

TEST(MaseModules, MatchReferences) {
  torch::manual_seed(11);
  c10::NoGradGuard no_grad;
  MaseConfig c = Tiny();
  const int64_t E = c.width, H = 2, B = 3, N = 7;
  c.fusion.depth = 2;
  nn::VitBlock vit(nn::VitBlockOptions(E, H));
  for (auto& p : vit->parameters()) p.normal_(0, 0.3);  // zero biases would hide mistakes
  Fusion fusion(c);
  for (auto& p : fusion->parameters()) p.normal_(0, 0.3);
  DinoHead head(E, c.head);
  for (auto& p : head->named_parameters())
    if (p.key() != "last_layer.weight_g") p.value().normal_(0, 0.3);
  head->last_layer->weight_g.uniform_(0.5, 1.5);  // the trained (norm_last_layer=false) case

  at::Tensor x = at::randn({B, N, E}), pad = at::zeros({B, N}, at::kBool);
  pad[1][N - 1] = true;
  pad[2][0] = true;
  at::Tensor audio = at::randn({B, 5, E}), visual = at::randn({B, 6, E});
  at::Tensor dropped = at::tensor({0, 1, 0}).to(at::kBool);
  at::Tensor cls = at::randn({B, E});
  const int64_t K = 50;
  at::Tensor sl = at::randn({B, K}) * 3, tl = at::randn({B, K}) * 3, centre = at::randn({K});
  at::Tensor zs = at::randn({B, N, E}), zt = at::randn({B, N, E});
  at::Tensor mask = at::rand({B, N}) < 0.5;
  mask[0][0] = true;

  io::TensorMap in{{"x", x},
                   {"pad", pad},
                   {"audio", audio},
                   {"visual", visual},
                   {"dropped", dropped},
                   {"cls", cls},
                   {"student_logits", sl},
                   {"teacher_logits", tl},
                   {"centre", centre},
                   {"zs", zs},
                   {"zt", zt},
                   {"mask", mask},
                   {"E", at::tensor(E)},
                   {"H", at::tensor(H)},
                   {"fusion_layers", at::tensor(c.fusion.depth)},
                   {"head_layers", at::tensor(c.head.layers)},
                   {"tau_s", at::tensor(0.1)},
                   {"tau_t", at::tensor(0.04)},
                   {"centre_m", at::tensor(0.9)},
                   {"tp", at::tensor(c.TimePatches())},
                   {"fp", at::tensor(c.FreqPatches())},
                   {"ema_base", at::tensor(0.99)},
                   {"ema_final", at::tensor(0.9995)},
                   {"ema_total", at::tensor(40)}};
  AddState(in, "vit.", *vit);
  AddState(in, "fusion.", *fusion);
  AddState(in, "head.", *head);
  TempDir dir;
  io::WriteNpz(dir / "in.npz", in);
  ASSERT_TRUE(Succeeded(RunPython("mase/mase_reference.py", dir / "in.npz " + dir / "out.npz")));
  const io::TensorMap ref = io::ReadNpz(dir / "out.npz");

  EXPECT_ALLCLOSE(vit(x), ref.at("vit"), kAtol, kRtol) << "ViT block";
  EXPECT_ALLCLOSE(vit(x, pad), ref.at("vit_pad"), kAtol, kRtol) << "ViT block, key padding";
  EXPECT_ALLCLOSE(fusion(audio, visual, dropped), ref.at("fusion"), kAtol, kRtol) << "fusion";
  EXPECT_ALLCLOSE(fusion(audio), ref.at("fusion_audio_only"), kAtol, kRtol) << "placeholders";
  EXPECT_ALLCLOSE(head(cls), ref.at("head"), kAtol, kRtol) << "DINO head";
  EXPECT_ALLCLOSE(DinoLoss(sl, tl, centre, 0.1, 0.04), ref.at("dino_loss"), 1e-5, 1e-5);
  EXPECT_ALLCLOSE(UpdatedCentre(centre, tl, 0.9), ref.at("centre"), 1e-6, 1e-6);
  EXPECT_ALLCLOSE(MaskedRegressionLoss(zs, zt, mask), ref.at("reg"), 1e-4, 1e-5) << "L_reg";
  EXPECT_ALLCLOSE(AudioPositions(c.TimePatches(), c.FreqPatches(), E), ref.at("audio_pos"), 1e-6,
                  1e-6);
  MaseDistillationConfig d;
  d.ema_momentum = 0.99;
  d.ema_momentum_final = 0.9995;
  std::vector<double> m;
  for (int64_t s = 0; s <= 40; ++s) m.push_back(EmaMomentum(d, s, 40));
  EXPECT_ALLCLOSE(at::tensor(m, at::kDouble), ref.at("momentum"), 1e-12, 0);
}

TEST(MaseLosses, EmaUpdateFollowsItsFormula) {
  torch::manual_seed(5);
  std::vector<at::Tensor> t{at::randn({4, 3}), at::randn({7})},
      s{at::randn({4, 3}), at::randn({7})};
  std::vector<at::Tensor> want;
  const double m = 0.996;
  for (size_t i = 0; i < t.size(); ++i) {
    at::Tensor w = at::empty_like(t[i]);
    auto tp = t[i].contiguous().data_ptr<float>();
    auto sp = s[i].contiguous().data_ptr<float>();
    for (int64_t j = 0; j < t[i].numel(); ++j)
      w.data_ptr<float>()[j] = static_cast<float>(m * tp[j] + (1 - m) * sp[j]);
    want.push_back(w);
  }
  EmaUpdate(t, s, m);
  for (size_t i = 0; i < t.size(); ++i) EXPECT_ALLCLOSE(t[i], want[i], 1e-6, 1e-6);
}

// The patch embeddings compute their strided convolutions as one matrix product
// over the flattened patches: the same as at::conv2d / at::conv3d (what
// Audio-MAE's and VideoMAE's PatchEmbed call) with the same weights, with the
// input normalisation VideoMAE applies first.
TEST(MaseModules, PatchEmbeddingsAreTheStridedConvolutions) {
  torch::manual_seed(3);
  c10::NoGradGuard no_grad;
  const MaseConfig c = Tiny();
  const int64_t b = 2;
  AudioPatchEmbed audio(c);
  audio->proj->weight.normal_(0, 0.3);
  audio->proj->bias.normal_(0, 0.3);
  const at::Tensor mel = at::randn({b, c.MelFrames(), c.audio.mel.n_mels});
  const at::Tensor want_audio = at::conv2d(mel.unsqueeze(1), audio->proj->weight, audio->proj->bias,
                                           {c.audio.patch_time, c.audio.patch_freq})
                                    .flatten(2)
                                    .transpose(1, 2);
  EXPECT_ALLCLOSE(audio(mel), want_audio, 1e-5, 1e-5);

  TubeletEmbed visual(c);
  visual->proj->weight.normal_(0, 0.3);
  visual->proj->bias.normal_(0, 0.3);
  const auto& v = c.visual;
  const at::Tensor frames =
      at::randint(0, 256, {b, c.window_frames, 3, v.image_size, v.image_size}, at::kByte);
  const at::Tensor mean = at::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1, 1});
  const at::Tensor sd = at::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1, 1});
  const at::Tensor x = (frames.to(at::kFloat).div(255.0).transpose(1, 2) - mean) / sd;
  const at::Tensor want_visual = at::conv3d(x, visual->proj->weight, visual->proj->bias,
                                            {v.tubelet_frames, v.patch_size, v.patch_size})
                                     .flatten(2)
                                     .transpose(1, 2);
  const at::Tensor got = visual(frames);
  ASSERT_EQ(got.sizes(), want_visual.sizes());
  EXPECT_EQ(got.size(1), c.VisualTokens());
  EXPECT_ALLCLOSE(got, want_visual, 1e-4, 1e-5);
}

TEST(MaseLosses, TeacherTemperatureWarmup) {
  MaseDistillationConfig d;
  d.teacher_temp_start = 0.04;
  d.teacher_temp = 0.07;
  d.teacher_temp_warmup_steps = 10;
  EXPECT_DOUBLE_EQ(TeacherTemperature(d, 0), 0.04);
  EXPECT_NEAR(TeacherTemperature(d, 5), 0.055, 1e-12);
  EXPECT_DOUBLE_EQ(TeacherTemperature(d, 10), 0.07);
  EXPECT_DOUBLE_EQ(TeacherTemperature(d, 1000), 0.07);
}

}  // namespace
}  // namespace ethead::mase
