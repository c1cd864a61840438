#include "ethead/train/optimizer.h"

#include <ATen/ATen.h>
#include <ATen/core/grad_mode.h>
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::train {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

// Runs 6 steps of AdamW on `params` and compares with torch.optim.AdamW in
// the Python reference; `decay[i]`: parameter i is in the decayed group.
void CompareWithTorch(std::vector<std::pair<std::string, at::Tensor>> params,
                      const OptimizerConfig& c, const std::vector<double>& decay) {
  io::TensorMap in;
  for (size_t i = 0; i < params.size(); ++i) in["p" + std::to_string(i)] = params[i].second.clone();
  const int steps = 6;
  std::vector<double> lrs;
  std::vector<std::vector<at::Tensor>> grads(steps);
  for (int k = 0; k < steps; ++k) {
    lrs.push_back(LearningRate(c, k + 1, steps));
    for (size_t i = 0; i < params.size(); ++i) {
      grads[k].push_back(at::randn_like(params[i].second) * (k % 2 ? 0.1 : 2.0));
      in["g" + std::to_string(k) + "_" + std::to_string(i)] = grads[k][i];
    }
  }
  in["lrs"] = at::tensor(lrs, at::kDouble);
  in["hyper"] = at::tensor(
      std::vector<double>{c.lr, c.beta1, c.beta2, c.eps, c.weight_decay, c.grad_clip}, at::kDouble);
  in["decay"] = at::tensor(decay, at::kDouble);
  TempDir dir;
  io::WriteNpz(dir / "in.npz", in);
  ASSERT_TRUE(Succeeded(RunPython("train/adamw_reference.py", dir / "in.npz " + dir / "out.npz")));
  const io::TensorMap ref = io::ReadNpz(dir / "out.npz");

  AdamW opt(params, c);
  for (int k = 0; k < steps; ++k) {
    for (size_t i = 0; i < params.size(); ++i)
      params[i].second.mutable_grad() = grads[k][i].clone();
    const double norm = opt.ClipGradients().item<double>();
    EXPECT_NEAR(norm, ref.at("norm" + std::to_string(k)).item<double>(), 1e-6) << "step " << k;
    opt.Step(lrs[k]);
    opt.ZeroGrad();
  }
  for (size_t i = 0; i < params.size(); ++i)
    EXPECT_TRUE(
        at::allclose(params[i].second.detach(), ref.at("p" + std::to_string(i)), 1e-9, 1e-10))
        << params[i].first << ": max difference "
        << (params[i].second.detach() - ref.at("p" + std::to_string(i))).abs().max().item<double>();
  EXPECT_EQ(opt.steps(), steps);
}

OptimizerConfig Hyper() {
  OptimizerConfig c;
  c.lr = 3e-2;
  c.weight_decay = 0.05;
  c.grad_clip = 0.7;
  c.warmup_steps = 2;
  return c;
}

TEST(Optimizer, AdamWAndClippingMatchTorch) {
  at::manual_seed(3);
  CompareWithTorch({{"a", at::randn({4, 3}, at::kDouble).requires_grad_()},
                    {"b", at::randn({5}, at::kDouble).requires_grad_()}},
                   Hyper(), {1, 1});
}

// DINO's two groups: "lin.bias" and the 1-D "norm.weight" without decay,
// the matrices (and a 0-dim scalar, as len(shape) == 1 leaves it) with it.
TEST(Optimizer, NoDecayForBiasesAndNormsMatchesDinosGroups) {
  at::manual_seed(4);
  OptimizerConfig c = Hyper();
  c.weight_decay = 0.3;  // large, so that a wrong group shows
  c.no_decay_bias_and_norm = true;
  CompareWithTorch({{"lin.weight", at::randn({4, 3}, at::kDouble).requires_grad_()},
                    {"lin.bias", at::randn({4}, at::kDouble).requires_grad_()},
                    {"norm.weight", at::randn({3}, at::kDouble).requires_grad_()},
                    {"cls_token", at::randn({1, 1, 3}, at::kDouble).requires_grad_()},
                    {"scale", at::randn({}, at::kDouble).requires_grad_()}},
                   c, {1, 0, 0, 1, 1});
}

TEST(Optimizer, WarmupThenCosine) {
  OptimizerConfig c;
  c.lr = 1.0;
  c.warmup_steps = 10;
  c.schedule = "cosine";
  EXPECT_DOUBLE_EQ(LearningRate(c, 1, 110), 0.1);
  EXPECT_DOUBLE_EQ(LearningRate(c, 10, 110), 1.0);
  EXPECT_NEAR(LearningRate(c, 60, 110), 0.5, 1e-12);  // half-way through the decay
  EXPECT_NEAR(LearningRate(c, 110, 110), 0.0, 1e-12);
  c.schedule = "constant";
  EXPECT_DOUBLE_EQ(LearningRate(c, 100, 110), 1.0);
  c.schedule = "linear";
  EXPECT_THROW(c.Validate(), Error);
}

TEST(Optimizer, StateRoundTripContinuesIdentically) {
  at::manual_seed(5);
  OptimizerConfig c;
  c.warmup_steps = 0;
  auto make = [] {
    return std::vector<std::pair<std::string, at::Tensor>>{
        {"w", at::arange(6, at::kFloat).reshape({2, 3}).requires_grad_()}};
  };
  const at::Tensor g1 = at::randn({2, 3}), g2 = at::randn({2, 3});
  auto a = make();
  AdamW oa(a, c);
  a[0].second.mutable_grad() = g1.clone();
  oa.Step(1e-2);
  auto b = make();
  AdamW ob(b, c);
  {
    at::NoGradGuard ng;
    b[0].second.copy_(a[0].second);
  }
  ob.LoadState(oa.StateTensors(), oa.steps(), "test");
  a[0].second.mutable_grad() = g2.clone();
  b[0].second.mutable_grad() = g2.clone();
  oa.Step(1e-2);
  ob.Step(1e-2);
  EXPECT_TRUE(at::equal(a[0].second, b[0].second));
  EXPECT_THROW(ob.LoadState({}, 1, "empty"), Error);
}

}  // namespace
}  // namespace ethead::train
