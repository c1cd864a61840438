#include "ethead/diffusion/losses.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <vector>

#include "ethead/core/error.h"
#include "ethead/flame/rotations.h"

namespace ethead::diffusion {

void LossWeights::Validate() const {
  for (auto [name, w] : std::vector<std::pair<const char*, double>>{{"base", base},
                                                                    {"fm_vtx", fm_vtx},
                                                                    {"fm_vel", fm_vel},
                                                                    {"fm_acc", fm_acc},
                                                                    {"hm_pos", hm_pos},
                                                                    {"hm_vel", hm_vel},
                                                                    {"hm_acc", hm_acc}})
    ETHEAD_CHECK(w >= 0, "config key '", name, "' must be >= 0, got ", w);
}

namespace {
at::Tensor FrameMask(const at::Tensor& mask, const at::Tensor& like) {
  if (mask.defined()) {
    ETHEAD_CHECK(mask.dim() == 2 && mask.size(0) == like.size(0) && mask.size(1) == like.size(1),
                 "loss: mask must be (", like.size(0), ", ", like.size(1), "), got ", mask.sizes());
    return mask.to(like.scalar_type());
  }
  return at::ones({like.size(0), like.size(1)}, like.options());
}

// k-th forward difference along the frame axis.
at::Tensor Diff(const at::Tensor& x, int64_t k) {
  at::Tensor d = x;
  for (int64_t i = 0; i < k; ++i) d = d.narrow(1, 1, d.size(1) - 1) - d.narrow(1, 0, d.size(1) - 1);
  return d;
}
}  // namespace

at::Tensor DifferenceMask(const at::Tensor& mask, int64_t k) {
  at::Tensor m = mask;
  for (int64_t i = 0; i < k; ++i) m = m.narrow(1, 1, m.size(1) - 1) * m.narrow(1, 0, m.size(1) - 1);
  return m;
}

at::Tensor MaskedMse(const at::Tensor& pred, const at::Tensor& target, const at::Tensor& mask,
                     const at::Tensor& count) {
  ETHEAD_CHECK(pred.sizes() == target.sizes() && pred.dim() >= 2, "loss: prediction ", pred.sizes(),
               " and target ", target.sizes(), " must agree and be (B, L, ...)");
  at::Tensor m = FrameMask(mask, pred);
  const int64_t per_frame = pred.numel() / std::max<int64_t>(1, pred.size(0) * pred.size(1));
  at::Tensor sq = (pred - target).pow(2).reshape({pred.size(0), pred.size(1), -1}).sum(-1);
  // No host sync: an all-padding batch gives 0 / 1e-12-clamped count = 0.
  return (sq * m).sum() / ((count.defined() ? count : m.sum()) * per_frame).clamp_min(1e-12);
}

at::Tensor AccelerationEnergy(const at::Tensor& x, const at::Tensor& mask,
                              const at::Tensor& count) {
  const at::Tensor acc = Diff(x, 2);
  return MaskedMse(acc, at::zeros_like(acc), DifferenceMask(FrameMask(mask, x), 2), count);
}

LossTerms TalkingHeadLosses(const at::Tensor& params, const at::Tensor& params_hat,
                            const at::Tensor& vertices, const at::Tensor& vertices_hat,
                            const at::Tensor& R, const at::Tensor& R_hat, const at::Tensor& mask,
                            const LossWeights& w,
                            const std::map<std::string, std::pair<double, at::Tensor>>& extra,
                            const CountReducer& reduce_counts) {
  at::Tensor m = FrameMask(mask, params);
  const at::Tensor m1 = DifferenceMask(m, 1), m2 = DifferenceMask(m, 2);
  at::Tensor counts = at::stack({m.sum(), m1.sum(), m2.sum()});
  if (reduce_counts) counts = reduce_counts(counts.detach());
  const at::Tensor n0 = counts[0], n1 = counts[1], n2 = counts[2];
  LossTerms t;
  t["base"] = MaskedMse(params_hat, params, m, n0);
  t["fm_vtx"] = MaskedMse(vertices_hat, vertices, m, n0);
  t["fm_vel"] = MaskedMse(Diff(vertices_hat, 1), Diff(vertices, 1), m1, n1);
  t["fm_acc"] = AccelerationEnergy(vertices_hat, m, n2);
  at::Tensor angle = flame::GeodesicDistance(R_hat, R);  // (B, L)
  t["hm_pos"] = (angle * m).sum() / n0.clamp_min(1e-12);
  t["hm_vel"] = MaskedMse(Diff(R_hat, 1), Diff(R, 1), m1, n1);
  t["hm_acc"] = AccelerationEnergy(R_hat, m, n2);
  at::Tensor total = w.base * t["base"] + w.fm_vtx * t["fm_vtx"] + w.fm_vel * t["fm_vel"] +
                     w.fm_acc * t["fm_acc"] + w.hm_pos * t["hm_pos"] + w.hm_vel * t["hm_vel"] +
                     w.hm_acc * t["hm_acc"];
  for (const auto& [name, term] : extra) {
    ETHEAD_CHECK(!t.count(name) && name != "total", "loss: extra term '", name,
                 "' clashes with a built-in term");
    t[name] = term.second;
    total = total + term.first * term.second;
  }
  t["total"] = total;
  return t;
}

}  // namespace ethead::diffusion
