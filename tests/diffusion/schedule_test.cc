// The schedule and the samplers against DiffPoseTalk's formulas (numpy,
// float64), plus properties that follow from the mathematics.
#include "ethead/diffusion/schedule.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/utils.h>

#include "common/test_util.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::diffusion {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

TEST(Schedule, CosineMatchesReferenceFormula) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(RunPython("diffusion/schedule_reference.py", (dir / "ref.npz") + " 500")));
  io::TensorMap ref = io::ReadNpz(dir / "ref.npz");
  NoiseSchedule sched;  // the paper's default: cosine, 500 steps
  EXPECT_EQ(sched.num_timesteps(), 500);
  EXPECT_TRUE(at::allclose(sched.betas(), ref.at("betas"), 1e-12, 1e-12));
  EXPECT_TRUE(at::allclose(sched.alpha_bars(), ref.at("alpha_bars"), 1e-10, 1e-12));
  std::vector<double> posterior_std;
  for (int64_t t = 0; t <= 500; ++t) posterior_std.push_back(sched.posterior_std(t));
  // float64 both: rtol about one float64 rounding unit.
  EXPECT_ALLCLOSE(at::tensor(posterior_std, at::kDouble), ref.at("posterior_std"), 1e-12, 1e-15);
  EXPECT_DOUBLE_EQ(sched.alpha_bar(0), 1.0);
  EXPECT_LT(sched.alpha_bar(500), 1e-3);

  const at::Tensor xt = ref.at("xt"), x0 = ref.at("x0"), z = ref.at("z");
  auto ddpm = MakeSamplerSteps(sched, SamplerConfig{});
  ASSERT_EQ(ddpm.size(), 500u);
  auto step_at = [&](int64_t t) { return ddpm[500 - t]; };
  EXPECT_EQ(step_at(500).t, 500);
  EXPECT_EQ(step_at(1).t_prev, 0);
  for (auto [t, key] : std::vector<std::pair<int64_t, const char*>>{
           {500, "ddpm_T"}, {250, "ddpm_half"}, {2, "ddpm_2"}, {1, "ddpm_1"}})
    EXPECT_TRUE(at::allclose(ApplyStep(step_at(t), xt, x0, z), ref.at(key), 1e-10, 1e-10)) << key;

  SamplerConfig dc;
  dc.kind = "ddim";
  dc.sampling_steps = 10;
  auto ddim = MakeSamplerSteps(sched, dc);
  ASSERT_EQ(ddim.size(), 10u);
  EXPECT_EQ(ddim[0].t, 500);
  EXPECT_EQ(ddim[0].t_prev, 450);
  EXPECT_EQ(ddim.back().t, 50);
  EXPECT_EQ(ddim.back().t_prev, 0);
  EXPECT_TRUE(at::allclose(ApplyStep(ddim[0], xt, x0, z), ref.at("ddim_0"), 1e-10, 1e-10));
  dc.eta = 0.5;
  EXPECT_TRUE(at::allclose(ApplyStep(MakeSamplerSteps(sched, dc).back(), xt, x0, z),
                           ref.at("ddim_last"), 1e-10, 1e-10));
  dc.eta = 1.0;
  EXPECT_TRUE(at::allclose(ApplyStep(MakeSamplerSteps(sched, dc)[0], xt, x0, z), ref.at("ddim_1"),
                           1e-10, 1e-10));
}

TEST(Schedule, DdimWithEtaOneOnAllStepsIsDdpm) {
  NoiseSchedule sched(ScheduleConfig{});
  SamplerConfig dc;
  dc.kind = "ddim";
  dc.eta = 1.0;
  auto a = MakeSamplerSteps(sched, SamplerConfig{}), b = MakeSamplerSteps(sched, dc);
  ASSERT_EQ(a.size(), b.size());
  std::vector<double> ca, cb;  // (c_xt, c_x0, c_noise) of every step
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].t, b[i].t);
    ca.insert(ca.end(), {a[i].c_xt, a[i].c_x0, a[i].c_noise});
    cb.insert(cb.end(), {b[i].c_xt, b[i].c_x0, b[i].c_noise});
  }
  // float64 both: rtol about one float64 rounding unit.
  EXPECT_TRUE(
      ethead::testing::AllCloseFlat(ca, cb, {static_cast<int64_t>(a.size()), 3}, 1e-9, 1e-15));
}

TEST(Schedule, OracleDenoiserRecoversTheSample) {
  // If the network always predicts the true x0, every sampler ends on it.
  NoiseSchedule sched;
  at::Tensor x0 = at::randn({3, 32, 53});
  for (const char* kind : {"ddpm", "ddim"}) {
    SamplerConfig c;
    c.kind = kind;
    c.sampling_steps = std::string(kind) == "ddim" ? 25 : 0;
    at::Tensor x = at::randn_like(x0);
    for (const auto& s : MakeSamplerSteps(sched, c)) x = ApplyStep(s, x, x0, at::randn_like(x0));
    EXPECT_TRUE(at::allclose(x, x0, 1e-5, 1e-5)) << kind;
  }
}

TEST(Schedule, AddNoiseGathersPerSampleTimesteps) {
  torch::manual_seed(11);
  NoiseSchedule sched;
  at::Tensor x0 = at::randn({4, 6, 3}), eps = at::randn({4, 6, 3});
  at::Tensor t = at::tensor({0, 1, 250, 500}, at::kLong);
  at::Tensor xt = sched.AddNoise(x0, eps, t);
  for (int64_t i = 0; i < 4; ++i) {
    const double ab = sched.alpha_bar(t[i].item<int64_t>());
    EXPECT_TRUE(
        at::allclose(xt[i], std::sqrt(ab) * x0[i] + std::sqrt(1 - ab) * eps[i], 1e-5, 1e-6));
  }
  at::Tensor s = sched.SampleTimesteps(10000, at::kCPU);
  EXPECT_EQ(s.min().item<int64_t>(), 1);
  EXPECT_EQ(s.max().item<int64_t>(), 500);
}

TEST(Schedule, ConfigErrors) {
  EXPECT_THROW(ResolveConfig<ScheduleConfig>("", {"kind=quadratic"}), Error);
  EXPECT_THROW(ResolveConfig<ScheduleConfig>("", {"num_timesteps=0"}), Error);
  SamplerConfig c;
  c.sampling_steps = 50;  // DDPM with fewer steps is not DDPM
  EXPECT_THROW(MakeSamplerSteps(NoiseSchedule(), c), Error);
  c.kind = "ddim";
  c.sampling_steps = 501;
  EXPECT_THROW(MakeSamplerSteps(NoiseSchedule(), c), Error);
}

}  // namespace
}  // namespace ethead::diffusion
