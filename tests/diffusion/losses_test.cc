// Each loss term against its formula written out frame by frame (double
// precision loops), with padding.
#include "ethead/diffusion/losses.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/utils.h>

#include <algorithm>
#include <cmath>

#include "ethead/core/error.h"
#include "ethead/flame/rotations.h"

namespace ethead::diffusion {
namespace {

// mean over real frames t (and, for differences, real neighbours) of the mean
// over the frame's elements of the squared k-th difference of a − b (b may be
// undefined: the smoothness term).
double Reference(const at::Tensor& a, const at::Tensor& b, const at::Tensor& mask, int k) {
  const int64_t B = a.size(0), L = a.size(1);
  at::Tensor x = b.defined() ? a.to(at::kDouble) - b.to(at::kDouble) : a.to(at::kDouble);
  x = x.reshape({B, L, -1});
  const int64_t E = x.size(2);
  double sum = 0, count = 0;
  for (int64_t i = 0; i < B; ++i) {
    for (int64_t t = 0; t + k < L; ++t) {
      bool real = true;
      for (int64_t j = 0; j <= k; ++j) real = real && mask[i][t + j].item<bool>();
      if (!real) continue;
      for (int64_t e = 0; e < E; ++e) {
        double d = k == 0   ? x[i][t][e].item<double>()
                   : k == 1 ? x[i][t + 1][e].item<double>() - x[i][t][e].item<double>()
                            : x[i][t + 2][e].item<double>() - 2 * x[i][t + 1][e].item<double>() +
                                  x[i][t][e].item<double>();
        sum += d * d;
      }
      count += E;
    }
  }
  return sum / count;
}

TEST(Losses, EveryTermMatchesItsFormula) {
  torch::manual_seed(5);
  const int64_t B = 2, L = 7, V = 4, D = 3;
  at::Tensor p = at::randn({B, L, D}), ph = at::randn({B, L, D});
  at::Tensor v = at::randn({B, L, V, 3}) * 0.01, vh = at::randn({B, L, V, 3}) * 0.01;
  at::Tensor R = flame::AxisAngleToMatrix(at::randn({B, L, 3}) * 0.3);
  at::Tensor Rh = flame::AxisAngleToMatrix(at::randn({B, L, 3}) * 0.3);
  at::Tensor mask = at::ones({B, L}, at::kBool);
  mask[1][5] = false;
  mask[1][6] = false;
  LossWeights w;
  auto t = TalkingHeadLosses(p, ph, v, vh, R, Rh, mask, w, {{"emo", {0.25, at::tensor(2.0)}}});
  EXPECT_NEAR(t["base"].item<double>(), Reference(ph, p, mask, 0), 1e-6);
  EXPECT_NEAR(t["fm_vtx"].item<double>(), Reference(vh, v, mask, 0), 1e-9);
  EXPECT_NEAR(t["fm_vel"].item<double>(), Reference(vh, v, mask, 1), 1e-9);
  EXPECT_NEAR(t["fm_acc"].item<double>(), Reference(vh, at::Tensor(), mask, 2), 1e-9);
  EXPECT_NEAR(t["hm_vel"].item<double>(), Reference(Rh, R, mask, 1), 1e-6);
  EXPECT_NEAR(t["hm_acc"].item<double>(), Reference(Rh, at::Tensor(), mask, 2), 1e-6);
  // geodesic: arccos((tr(R̂ Rᵀ) − 1) / 2), the paper's formula
  double sum = 0, n = 0;
  for (int64_t i = 0; i < B; ++i)
    for (int64_t f = 0; f < L; ++f) {
      if (!mask[i][f].item<bool>()) continue;
      at::Tensor m = Rh[i][f].to(at::kDouble).matmul(R[i][f].to(at::kDouble).t());
      sum += std::acos(std::clamp((m.trace().item<double>() - 1) / 2, -1.0, 1.0));
      n += 1;
    }
  EXPECT_NEAR(t["hm_pos"].item<double>(), sum / n, 1e-5);
  double total = 0.25 * 2.0;
  for (auto [k, wk] : std::vector<std::pair<const char*, double>>{{"base", w.base},
                                                                  {"fm_vtx", w.fm_vtx},
                                                                  {"fm_vel", w.fm_vel},
                                                                  {"fm_acc", w.fm_acc},
                                                                  {"hm_pos", w.hm_pos},
                                                                  {"hm_vel", w.hm_vel},
                                                                  {"hm_acc", w.hm_acc}})
    total += wk * t[k].item<double>();
  EXPECT_NEAR(t["total"].item<double>(), total, 1e-4 * std::abs(total));
  EXPECT_DOUBLE_EQ(t["emo"].item<double>(), 2.0);
}

TEST(Losses, PaddedFramesCarryNoGradient) {
  at::Tensor p = at::randn({1, 5, 2}), ph = at::randn({1, 5, 2}).requires_grad_();
  at::Tensor v = at::randn({1, 5, 3, 3}), vh = at::randn({1, 5, 3, 3}).requires_grad_();
  at::Tensor R = flame::AxisAngleToMatrix(at::randn({1, 5, 3}));
  at::Tensor Rh = flame::AxisAngleToMatrix(at::randn({1, 5, 3})).requires_grad_();
  at::Tensor mask = at::tensor({1, 1, 1, 0, 0}).to(at::kBool).unsqueeze(0);
  TalkingHeadLosses(p, ph, v, vh, R, Rh, mask, LossWeights{})["total"].backward();
  EXPECT_EQ(ph.grad().narrow(1, 3, 2).abs().sum().item<float>(), 0.f);
  EXPECT_EQ(vh.grad().narrow(1, 3, 2).abs().sum().item<float>(), 0.f);
  EXPECT_EQ(Rh.grad().narrow(1, 3, 2).abs().sum().item<float>(), 0.f);
  EXPECT_GT(vh.grad().narrow(1, 0, 3).abs().sum().item<float>(), 0.f);
  EXPECT_THROW(TalkingHeadLosses(p, ph, v, vh, R, Rh, mask, LossWeights{},
                                 {{"base", {1.0, at::tensor(1.0)}}}),
               Error);
}

}  // namespace
}  // namespace ethead::diffusion
