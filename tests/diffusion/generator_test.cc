// Sliding windows and the cascade's sampling mechanics.
#include "ethead/diffusion/generator.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "ethead/core/error.h"

namespace ethead::diffusion {
namespace {

TEST(WindowSlice, PrefixFromStartAndRepeatPastTheEnd) {
  at::Tensor x = at::arange(10, at::kFloat).view({1, 10, 1});
  at::Tensor start = at::full({1, 2, 1}, -1.f);
  // first window: two start frames, then frames 0..3
  EXPECT_TRUE(at::equal(WindowSlice(x, 0, 2, 4, start).flatten(),
                        at::tensor({-1.f, -1.f, 0.f, 1.f, 2.f, 3.f})));
  // a middle window: frames 2..7
  EXPECT_TRUE(at::equal(WindowSlice(x, 4, 2, 4, start).flatten(),
                        at::tensor({2.f, 3.f, 4.f, 5.f, 6.f, 7.f})));
  // the last window runs past the end: frame 9 repeats
  EXPECT_TRUE(at::equal(WindowSlice(x, 8, 2, 4, start).flatten(),
                        at::tensor({6.f, 7.f, 8.f, 9.f, 9.f, 9.f})));
  EXPECT_THROW(WindowSlice(x, 0, 2, 4, at::Tensor()), Error);
}

DenoiserConfig Tiny(int64_t motion, int64_t cond) {
  DenoiserConfig c;
  c.motion_dim = motion;
  c.cond_motion_dim = cond;
  c.content_dim = 8;
  c.emotion_dim = 6;
  c.shape_dim = 4;
  c.width = 16;
  c.layers = 1;
  c.heads = 2;
  c.window = 5;
  c.prefix = 2;
  c.num_timesteps = 20;
  c.dropout = 0;
  return c;
}

// The tiny face (7) and head (6, conditioned on the face) pair, 20 steps, in eval mode.
TalkingHeadGenerator TinyGenerator() {
  ScheduleConfig sc;
  sc.num_timesteps = 20;
  TalkingHeadGenerator g(Tiny(7, 0), Tiny(6, 7), sc);
  g->eval();
  return g;
}

// One utterance of n frames of random speech for the tiny pair, and DDIM 4.
SpeechFeatures OneUtterance(int64_t n) {
  SpeechFeatures sp;
  sp.content = at::randn({1, n, 8});
  sp.emotion = at::randn({1, n, 6});
  sp.shape = at::randn({1, 4});
  return sp;
}
SamplerConfig Ddim4() {
  SamplerConfig s;
  s.kind = "ddim";
  s.sampling_steps = 4;
  return s;
}

TEST(Generator, AnyLengthDeterministicPerSeed) {
  TalkingHeadGenerator g = TinyGenerator();
  torch::NoGradGuard ng;
  for (int64_t n : {1, 5, 12}) {
    SpeechFeatures sp;
    sp.content = at::randn({2, n, 8});
    sp.emotion = at::randn({2, n, 6});
    sp.shape = at::randn({2, 4});
    sp.lengths = at::tensor({n, std::max<int64_t>(1, n - 3)}, at::kLong);
    SamplerConfig ddpm, ddim;
    ddim.kind = "ddim";
    ddim.sampling_steps = 4;
    auto a = g->Sample(sp, ddpm, 7), b = g->Sample(sp, ddpm, 7), c = g->Sample(sp, ddpm, 8);
    EXPECT_EQ(a.face.sizes(), (at::IntArrayRef{2, n, 7}));
    EXPECT_EQ(a.head.sizes(), (at::IntArrayRef{2, n, 6}));
    EXPECT_TRUE(at::equal(a.face, b.face) && at::equal(a.head, b.head)) << n;
    EXPECT_FALSE(at::equal(a.face, c.face)) << n;
    EXPECT_TRUE(a.face.isfinite().all().item<bool>() && a.head.isfinite().all().item<bool>());
    auto d = g->Sample(sp, ddim, 7);
    EXPECT_EQ(d.face.sizes(), a.face.sizes());
  }
}

// Window w is conditioned on the last T_p frames generated before it, and on
// nothing later: changing the speech of window 1's frames that window 2 does
// not see (all but its T_p prefix frames) leaves window 0 alone and changes
// window 2 only through the generated prefix it inherits.
TEST(Generator, WindowsAreCausalAndCarryTheirPrefix) {
  TalkingHeadGenerator g = TinyGenerator();
  torch::NoGradGuard ng;
  const int64_t tw = 5, tp = 2, n = 3 * tw;
  const SpeechFeatures sp = OneUtterance(n);
  const SamplerConfig ddim = Ddim4();
  SpeechFeatures other = sp;
  other.content = sp.content.clone();
  other.content.narrow(1, tw, tw - tp).add_(3.0);  // window 1's frames 5..7
  const auto a = g->Sample(sp, ddim, 1), b = g->Sample(other, ddim, 1);
  auto window = [&](const at::Tensor& x, int64_t w) { return x.narrow(1, w * tw, tw); };
  for (const auto& [x, y] : {std::pair{a.face, b.face}, std::pair{a.head, b.head}}) {
    EXPECT_TRUE(at::equal(window(x, 0), window(y, 0)));      // before: untouched
    EXPECT_FALSE(at::allclose(window(x, 1), window(y, 1)));  // its own speech
    EXPECT_FALSE(at::allclose(window(x, 2), window(y, 2)));  // through the prefix only
  }
}

// Border blending (SamplerConfig::border_blend = K): the first window and
// every frame of window 1 from K on are untouched, and window 1's first K
// frames move by one offset δ scaled by 1 − k/K (a rank-one change:
// difference / weight is the same δ for every k < K). δ is p − p̂: it brings
// the frame the network puts at the last prefix slot back onto the real one.
TEST(Generator, BorderBlendMovesOnlyTheFirstFramesOfLaterWindows) {
  EXPECT_EQ(SamplerConfig().border_blend, 4);  // on by default; 0 is the paper's sampler
  TalkingHeadGenerator g = TinyGenerator();
  torch::NoGradGuard ng;
  const int64_t tw = 5, n = 2 * tw, k_blend = 3;
  const SpeechFeatures sp = OneUtterance(n);
  SamplerConfig plain = Ddim4();
  plain.border_blend = 0;
  SamplerConfig blend = plain;
  blend.border_blend = k_blend;
  const auto a = g->Sample(sp, plain, 3), b = g->Sample(sp, blend, 3);
  const at::Tensor &x = a.face, &y = b.face;
  EXPECT_TRUE(at::equal(x.narrow(1, 0, tw), y.narrow(1, 0, tw)));  // first window
  EXPECT_TRUE(at::allclose(x.narrow(1, tw + k_blend, tw - k_blend),
                           y.narrow(1, tw + k_blend, tw - k_blend), 1e-5, 1e-6));
  const at::Tensor delta0 = y[0][tw] - x[0][tw];
  EXPECT_GT(delta0.abs().max().item<float>(), 1e-4);
  for (int64_t k = 1; k < k_blend; ++k) {
    const double wk = 1.0 - static_cast<double>(k) / k_blend;
    EXPECT_TRUE(at::allclose((y[0][tw + k] - x[0][tw + k]) / wk, delta0, 1e-4, 1e-5)) << k;
  }
  // The head: its first window alike; its window 1 is conditioned on the
  // blended face window, so all of it follows (and is blended itself).
  EXPECT_TRUE(at::equal(a.head.narrow(1, 0, tw), b.head.narrow(1, 0, tw)));
  EXPECT_FALSE(at::allclose(a.head.narrow(1, tw + k_blend, tw - k_blend),
                            b.head.narrow(1, tw + k_blend, tw - k_blend), 1e-5, 1e-6));
  SamplerConfig bad = plain;
  bad.border_blend = -1;
  EXPECT_THROW(bad.Validate(), Error);
}

// SampleOptions::bf16: the steps run on bf16 copies of the denoisers, within
// bf16's precision of the fp32 result, and the copies follow the weights: after
// an in-place change the result is that of a fresh generator with the new
// weights (whose copies are made from them), and the denoisers stay fp32.
TEST(Generator, Bf16CopiesFollowTheWeights) {
  TalkingHeadGenerator g = TinyGenerator();
  torch::NoGradGuard ng;
  const SpeechFeatures sp = OneUtterance(12);
  SamplerConfig ddim = Ddim4();
  SampleOptions fp32, bf16;
  fp32.seed = bf16.seed = 5;
  bf16.bf16 = true;
  const auto a = g->Sample(sp, ddim, fp32), b = g->Sample(sp, ddim, bf16);
  ASSERT_EQ(b.face.scalar_type(), at::kFloat);
  for (const auto& [x, y] : {std::pair{a.face, b.face}, std::pair{a.head, b.head}}) {
    const double diff = (x - y).abs().max().item<double>();
    EXPECT_GT(diff, 0.0);
    EXPECT_LT(diff, 0.05 * x.abs().max().item<double>());
  }
  for (const auto& p : g->parameters()) EXPECT_EQ(p.scalar_type(), at::kFloat);
  for (auto& p : g->parameters()) p.mul_(1.05);
  const auto c = g->Sample(sp, ddim, bf16);
  auto fresh = std::dynamic_pointer_cast<TalkingHeadGeneratorImpl>(g->clone());
  const auto d = fresh->Sample(sp, ddim, bf16);
  EXPECT_FALSE(at::equal(b.face, c.face));
  EXPECT_TRUE(at::equal(c.face, d.face) && at::equal(c.head, d.head));
}

TEST(Generator, RejectsInconsistentConfigs) {
  ScheduleConfig sc;
  sc.num_timesteps = 20;
  EXPECT_THROW(TalkingHeadGenerator(Tiny(7, 0), Tiny(6, 5), sc), Error);  // cond != face dim
  DenoiserConfig h = Tiny(6, 7);
  h.window = 6;
  EXPECT_THROW(TalkingHeadGenerator(Tiny(7, 0), h, sc), Error);
  sc.num_timesteps = 30;
  EXPECT_THROW(TalkingHeadGenerator(Tiny(7, 0), Tiny(6, 7), sc), Error);
}

}  // namespace
}  // namespace ethead::diffusion
