// The denoiser's wiring: shapes, the alignment mask, the cascade input,
// the input-enhancement hook and padding.
#include "ethead/diffusion/denoiser.h"

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>
#include <gtest/gtest.h>
#include <torch/nn/init.h>

#include "../../src/diffusion/graphed_step.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"

namespace ethead::diffusion {
namespace {

DenoiserConfig Tiny() {
  DenoiserConfig c;
  c.motion_dim = 5;
  c.content_dim = 12;
  c.emotion_dim = 10;
  c.shape_dim = 4;
  c.width = 16;
  c.layers = 2;
  c.heads = 2;
  c.window = 6;
  c.prefix = 2;
  c.num_timesteps = 50;
  c.dropout = 0.0;
  return c;
}

DenoiserInputs Inputs(const DenoiserConfig& c, int64_t b) {
  const int64_t l = c.frames();
  DenoiserInputs in;
  in.motion = at::randn({b, l, c.motion_dim});
  in.timesteps = at::randint(1, c.num_timesteps + 1, {b}, at::kLong);
  in.shape = at::randn({b, c.shape_dim});
  in.content = at::randn({b, l, c.content_dim});
  in.emotion = at::randn({b, l, c.emotion_dim});
  if (c.cond_motion_dim) in.cond_motion = at::randn({b, l, c.cond_motion_dim});
  if (c.enhancement_dim) in.enhancement = at::randn({b, l, c.enhancement_dim});
  return in;
}

// Makes every AdaLN active (they start as plain LayerNorms).
void Randomise(Denoiser& d) {
  for (auto& p : d->named_parameters())
    if (p.key().find("norm.proj") != std::string::npos) torch::nn::init::normal_(p.value(), 0, 0.3);
}

at::Tensor FrameDiff(const at::Tensor& a, const at::Tensor& b) {
  return (a - b).abs().amax({0, 2});  // (L,)
}

TEST(Denoiser, ShapesAndParameterNames) {
  Denoiser d(Tiny());
  d->eval();
  torch::NoGradGuard ng;
  at::Tensor out = d(Inputs(Tiny(), 3));
  EXPECT_EQ(out.sizes(), (at::IntArrayRef{3, 8, 5}));
  auto names = d->named_parameters().keys();
  auto has = [&](const std::string& n) {
    return std::find(names.begin(), names.end(), n) != names.end();
  };
  EXPECT_TRUE(has("decoder.layers.1.multihead_attn.in_proj_weight"));
  EXPECT_TRUE(has("emotion_norm.proj.weight"));
  EXPECT_TRUE(has("time_embed.map.0.weight"));
  EXPECT_FALSE(has("cond_proj.weight"));
  EXPECT_EQ(d->StartMotion(3).sizes(), (at::IntArrayRef{3, 2, 5}));
}

TEST(Denoiser, SpeechFrameReachesOnlyItsMotionFrameInOneLayer) {
  // One decoder layer: self-attention comes before the cross-attention, so
  // content frame j can only reach output frame j.
  DenoiserConfig c = Tiny();
  c.layers = 1;
  Denoiser d(c);
  d->eval();
  Randomise(d);
  torch::NoGradGuard ng;
  DenoiserInputs in = Inputs(c, 2);
  at::Tensor a = d(in);
  in.content = in.content.clone();
  in.content.select(1, 5).add_(1.0);
  at::Tensor diff = FrameDiff(a, d(in));
  for (int64_t i = 0; i < c.frames(); ++i) {
    if (i == 5) {
      EXPECT_GT(diff[i].item<float>(), 1e-4);
    } else {
      EXPECT_LT(diff[i].item<float>(), 1e-6) << "frame " << i;
    }
  }
}

TEST(Denoiser, HeadGeneratorDependsOnFaceMotion) {
  DenoiserConfig c = Tiny();
  c.motion_dim = 6;
  c.cond_motion_dim = 5;
  Denoiser d(c);
  d->eval();
  torch::NoGradGuard ng;
  DenoiserInputs in = Inputs(c, 2);
  at::Tensor a = d(in);
  in.cond_motion = in.cond_motion + 0.5;
  EXPECT_GT((a - d(in)).abs().max().item<float>(), 1e-4);
  in.cond_motion = at::Tensor();
  EXPECT_THROW(d(in), Error);
}

TEST(Denoiser, EnhancementModulatesEmotion) {
  DenoiserConfig c = Tiny();
  c.enhancement_dim = 7;
  Denoiser d(c);
  d->eval();
  torch::NoGradGuard ng;
  DenoiserInputs in = Inputs(c, 2);
  at::Tensor a = d(in);
  DenoiserInputs in2 = in;
  in2.enhancement = at::randn_like(in.enhancement);
  // Zero-initialised AdaLNs: the hook is inert until trained ...
  EXPECT_LT((a - d(in2)).abs().max().item<float>(), 1e-6);
  Randomise(d);
  // ... and active once its weights move.
  EXPECT_GT((d(in) - d(in2)).abs().max().item<float>(), 1e-4);
}

TEST(Denoiser, PaddedFramesDoNotLeak) {
  DenoiserConfig c = Tiny();
  Denoiser d(c);
  d->eval();
  Randomise(d);
  torch::NoGradGuard ng;
  DenoiserInputs in = Inputs(c, 1);
  in.padding = at::zeros({1, c.frames()}, at::kBool);
  in.padding.narrow(1, 6, 2).fill_(true);
  at::Tensor a = d(in);
  in.motion = in.motion.clone();
  in.motion.narrow(1, 6, 2).add_(3.0);
  in.content = in.content.clone();
  in.content.narrow(1, 6, 2).add_(3.0);
  at::Tensor diff = FrameDiff(a, d(in));
  for (int64_t i = 0; i < 6; ++i) EXPECT_LT(diff[i].item<float>(), 1e-6) << "frame " << i;
}

// The bf16 copy the samplers run (SampleOptions::bf16): every floating
// parameter and buffer rounded, made without moving the global random stream;
// a step in bf16 lands within bf16's precision of the fp32 network's.
TEST(Denoiser, Bf16CopyOfTheWholeNetwork) {
  DenoiserConfig c = Tiny();
  c.cond_motion_dim = 3;
  Denoiser d(c);
  Randomise(d);
  d->eval();
  const at::Tensor state = at::detail::getDefaultCPUGenerator().get_state();
  std::vector<std::pair<at::Tensor, at::Tensor>> pairs;
  Denoiser copy = detail::Bf16Copy(d, &pairs);
  EXPECT_TRUE(at::detail::getDefaultCPUGenerator().get_state().equal(state));
  ASSERT_EQ(pairs.size(), d->parameters().size() + d->buffers().size());
  for (const auto& [source, copied] : pairs) {
    EXPECT_NE(source.data_ptr(), copied.data_ptr());
    if (!source.is_floating_point()) {
      EXPECT_TRUE(copied.equal(source));  // the alignment mask
      continue;
    }
    EXPECT_EQ(copied.scalar_type(), at::kBFloat16);
    EXPECT_TRUE(copied.equal(source.to(at::kBFloat16)));
  }
  torch::NoGradGuard ng;
  const DenoiserInputs in = Inputs(c, 3);
  const DenoiserCondition cond = d->Condition(in);
  const DenoiserCondition cond16 = detail::CastCondition(cond, at::kBFloat16);
  EXPECT_EQ(cond16.cross[0].scalar_type(), at::kBFloat16);
  const at::Tensor ref = d->Denoise(in.motion, in.timesteps, cond);
  const at::Tensor out = detail::DenoiseInOwnPrecision(copy, in.motion, in.timesteps, cond16);
  EXPECT_EQ(out.scalar_type(), at::kFloat);
  const double err = (out - ref).abs().max().item<double>();
  EXPECT_LT(err, 0.05 * ref.abs().max().item<double>());
  EXPECT_GT(err, 0.0);
}

TEST(Denoiser, ConfigValidation) {
  EXPECT_THROW(ResolveConfig<DenoiserConfig>("", {"width=30", "heads=8"}), Error);
  EXPECT_THROW(ResolveConfig<DenoiserConfig>("", {"layers=0"}), Error);
  Denoiser d(Tiny());
  DenoiserInputs in = Inputs(Tiny(), 2);
  in.content = at::randn({2, 7, 12});
  EXPECT_THROW(d(in), Error);
}

}  // namespace
}  // namespace ethead::diffusion
