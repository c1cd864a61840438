// SelfDistillation on the tiny configuration: both losses fall over a few
// dozen AdamW steps on random batches; the statistics are what the masks and
// the head make them; UpdateTeacher is the EMA of its formula (teacher and
// centre); State / LoadState round trip; every ablation variant runs. And the
// prosody encoder's InfoNCE: trained on clips whose one moving region follows
// the prosody, its scores rank that region above the static background better
// than a randomly initialised encoder does.
#include "ethead/mase/self_distillation.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>
#include <gtest/gtest.h>
#include <torch/optim/adamw.h>

#include <cmath>
#include <cstdio>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/mase/losses.h"
#include "ethead/mase/masking.h"

namespace ethead::mase {
namespace {

using ethead::testing::SourcePath;

MaseConfig Tiny(const std::vector<std::string>& sets = {}) {
  return LoadMaseModelConfig(SourcePath("configs/mase_tiny.json"), sets);
}

MaseBatch RandomBatch(const MaseConfig& c, int64_t b) {
  MaseBatch batch;
  batch.mel = at::randn({b, c.MelFrames(), c.audio.mel.n_mels}) * 2 - 6;
  batch.saliency = at::rand({b, c.MelFrames()}) * 2;
  const int64_t s = c.visual.image_size;
  batch.frames = at::randint(0, 256, {b, c.window_frames, 3, s, s}, at::kByte);
  return batch;
}

double Mean(const std::vector<double>& v, size_t from, size_t to) {
  double s = 0;
  for (size_t i = from; i < to; ++i) s += v[i];
  return s / double(to - from);
}

// With the teacher and the centre held (momentum 1) the student must fit a
// fixed target: a test of both losses' gradient paths, from a student
// initialised away from the teacher.
TEST(SelfDistillation, BothLossesFallOnRandomBatches) {
  torch::manual_seed(1);
  const MaseConfig c =
      Tiny({"model.distillation.ema_momentum=1", "model.distillation.ema_momentum_final=1",
            "model.distillation.centre_momentum=1"});
  SelfDistillation model(c);
  model->train();
  {
    c10::NoGradGuard g;
    for (auto& p : model->student->parameters())
      if (p.dim() >= 2) p.add_(at::randn_like(p) * p.std());
  }
  torch::optim::AdamW opt(model->StudentParameters(), torch::optim::AdamWOptions(1e-3));
  std::vector<MaseBatch> batches;
  for (int i = 0; i < 4; ++i) batches.push_back(RandomBatch(c, 4));
  const int64_t steps = 32;
  std::vector<double> reg, cls;
  for (int64_t step = 0; step < steps; ++step) {
    const MaseStepOutput out = model->Forward(batches[step % 4], step, steps);
    opt.zero_grad();
    out.loss.backward();
    opt.step();
    model->UpdateTeacher(step, steps);
    reg.push_back(out.reg.item<double>());
    cls.push_back(out.cls.item<double>());
    if (step == 0) {
      EXPECT_NEAR(out.audio_masked_fraction.item<double>(), double(c.AudioMasked()) / 64, 1e-6);
      EXPECT_NEAR(out.visual_ratio.item<double>(), double(VisualMaskCount(c, 0, steps)) / 32, 1e-6);
      const double used = out.prototypes_used.item<double>();
      EXPECT_GE(used, 1);
      EXPECT_LE(used, 4);
      EXPECT_GT(out.teacher_entropy.item<double>(), 0);
      EXPECT_LE(out.teacher_entropy.item<double>(), std::log(double(c.head.out_dim)) + 1e-4);
      EXPECT_EQ(out.centre_norm.item<double>(), 0.0);  // DINO's centre starts at zero
      EXPECT_TRUE(std::isfinite(out.prosody.item<double>()));
    }
  }
  EXPECT_LT(Mean(reg, steps - 8, steps), 0.7 * Mean(reg, 0, 8)) << "L_reg";
  EXPECT_LT(Mean(cls, steps - 8, steps), 0.9 * Mean(cls, 0, 8)) << "L_cls";
  std::printf("L_reg %.4f -> %.4f, L_cls %.4f -> %.4f\n", Mean(reg, 0, 8),
              Mean(reg, steps - 8, steps), Mean(cls, 0, 8), Mean(cls, steps - 8, steps));
}

TEST(SelfDistillation, UpdateTeacherIsTheEmaOfItsFormula) {
  torch::manual_seed(2);
  const MaseConfig c =
      Tiny({"model.distillation.ema_momentum=0.9", "model.distillation.ema_momentum_final=0.99"});
  SelfDistillation model(c);
  model->train();
  torch::optim::AdamW opt(model->StudentParameters(), torch::optim::AdamWOptions(1e-2));
  const MaseStepOutput out = model->Forward(RandomBatch(c, 4), 3, 10);
  opt.zero_grad();
  out.loss.backward();
  opt.step();
  io::TensorMap before;  // State() aliases the live tensors
  for (const auto& [name, t] : model->State()) before[name] = t.clone();
  at::Tensor teacher_logits_mean = model->batch_centre.clone();
  model->UpdateTeacher(3, 10);
  const double m = 0.99 - (0.99 - 0.9) * (std::cos(M_PI * 3 / 10) + 1) / 2;
  const io::TensorMap after = model->State();
  int checked = 0;
  for (const auto& [name, t] : after) {
    if (name.rfind("teacher.", 0) != 0) continue;
    const std::string s = "student." + name.substr(8);
    at::Tensor want = before.at(name) * m + before.at(s) * (1 - m);
    EXPECT_ALLCLOSE(t, want, 1e-6, 1e-5) << name;
    ++checked;
  }
  EXPECT_GT(checked, 20);
  EXPECT_ALLCLOSE(after.at("centre"), before.at("centre") * 0.9 + teacher_logits_mean * 0.1, 1e-7,
                  1e-6);
  EXPECT_FALSE(model->batch_centre.defined()) << "a centre batch is used once";
}

TEST(SelfDistillation, StateRoundTripAndErrors) {
  torch::manual_seed(3);
  const MaseConfig c = Tiny();
  SelfDistillation a(c), b(c);
  {
    c10::NoGradGuard g;
    a->centre.uniform_();
  }
  b->LoadState(a->State(), "ckpt");
  for (const auto& [name, t] : a->State()) EXPECT_TRUE(at::equal(t, b->State().at(name))) << name;
  EXPECT_TRUE(a->State().count("centre") && a->State().count("teacher.head.last_layer.weight_v") &&
              a->State().count("prosody_encoder.convs.0.weight"));
  io::TensorMap bad = a->State();
  bad.erase("teacher.fusion.norm.weight");
  try {
    b->LoadState(bad, "ckpt/model.safetensors");
    FAIL() << "no error for a missing tensor";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ckpt/model.safetensors"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("teacher.fusion.norm.weight"), std::string::npos);
  }
  SelfDistillation other(Tiny({"model.width=48"}));
  EXPECT_THROW(other->LoadState(a->State(), "ckpt"), Error);
}

TEST(SelfDistillation, AblationVariantsRun) {
  for (const auto& sets :
       std::vector<std::vector<std::string>>{{"model.visual_branch=false"},
                                             {"model.masking.audio_masking=\"uniform\""},
                                             {"model.masking.visual_masking=\"random\""},
                                             {"model.distillation.modality_dropout=0"}}) {
    torch::manual_seed(4);
    const MaseConfig c = Tiny(sets);
    SelfDistillation model(c);
    model->train();
    const MaseStepOutput out = model->Forward(RandomBatch(c, 3), 0, 10);
    out.loss.backward();
    EXPECT_TRUE(std::isfinite(out.loss.item<double>())) << sets[0];
    if (!c.visual_branch || c.masking.visual_masking == "random")
      EXPECT_EQ(out.prosody.item<double>(), 0.0) << sets[0];
    if (c.distillation.modality_dropout == 0 || !c.visual_branch)
      EXPECT_EQ(out.student_dropped.item<double>(), 0.0) << sets[0];
  }
}

// Clips whose visual token at spatial position 0 moves with the prosody
// (s_t u) while the others are static background (w plus noise).
struct ProsodyClips {
  at::Tensor saliency;  // (B, mel_frames)
  at::Tensor visual;    // (B, T_v * S, D)
};

ProsodyClips MakeClips(const MaseConfig& c, int64_t b) {
  const int64_t t = c.VisualTimeSteps(), s = c.VisualSide() * c.VisualSide(), d = c.width;
  at::Tensor level = at::rand({b, t}) * 2;  // |z| per visual time step
  ProsodyClips clips;
  clips.saliency = level.repeat_interleave(c.MelFrames() / t, 1);
  at::Tensor u = at::ones({d}) / std::sqrt(double(d));
  at::Tensor w = at::linspace(-1, 1, d);
  at::Tensor v = w.view({1, 1, 1, d}).expand({b, t, s, d}).clone() + 0.05 * at::randn({b, t, s, d});
  v.select(2, 0).add_(level.unsqueeze(-1) * u);
  clips.visual = v.view({b, t * s, d});
  return clips;
}

// Fraction of each clip's top-T_v scored tokens that sit in the moving region.
double MovingInTop(const MaseConfig& c, ProsodyEncoder& enc, const ProsodyClips& clips) {
  c10::NoGradGuard g;
  at::Tensor scores = ProsodyScores(clips.visual, enc(clips.saliency));
  const int64_t t = c.VisualTimeSteps(), s = c.VisualSide() * c.VisualSide();
  at::Tensor top = std::get<1>(at::topk(scores, t, 1));
  return (top.remainder(s) == 0).to(at::kFloat).mean().item<double>();
}

TEST(ProsodyEncoder, InfoNceLearnsWhereTheProsodyMoves) {
  torch::manual_seed(6);
  const MaseConfig c = Tiny();
  ProsodyEncoder enc(c);
  const ProsodyClips held_out = MakeClips(c, 16);
  const double at_init = MovingInTop(c, enc, held_out);
  torch::optim::AdamW opt(enc->parameters(), torch::optim::AdamWOptions(1e-2));
  double first = 0, last = 0;
  for (int step = 0; step < 150; ++step) {
    const ProsodyClips clips = MakeClips(c, 16);
    at::Tensor loss = ProsodyInfoNce(enc(clips.saliency), clips.visual, 0.1);
    opt.zero_grad();
    loss.backward();
    opt.step();
    if (step < 10) first += loss.item<double>() / 10;
    if (step >= 140) last += loss.item<double>() / 10;
  }
  const double trained = MovingInTop(c, enc, held_out);
  // One motion direction: the centred targets of the time steps above and
  // below the clip's mean look alike to a cosine, so the loss can fall only
  // part of the way from log T_v.
  EXPECT_LT(last, first - 0.2) << "InfoNCE " << first << " -> " << last;
  std::printf("InfoNCE %.3f -> %.3f; moving region in the top ranks: init %.3f, trained %.3f\n",
              first, last, at_init, MovingInTop(c, enc, held_out));
  EXPECT_GT(trained, at_init + 0.2)
      << "moving region in the top ranks: init " << at_init << ", trained " << trained;
  EXPECT_GT(trained, 0.7);
}

}  // namespace
}  // namespace ethead::mase
