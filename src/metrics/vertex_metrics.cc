#include "ethead/metrics/vertex_metrics.h"

#include <ATen/ops/empty.h>

#include <algorithm>
#include <cmath>

#include "ethead/core/error.h"
#include "tensor_util.h"

namespace ethead::metrics {

LengthPolicy ParseLengthPolicy(const std::string& name) {
  if (name == "cut_to_gt") return LengthPolicy::kCutToGroundTruth;
  if (name == "cut_to_shorter") return LengthPolicy::kCutToShorter;
  ETHEAD_FAIL("length policy: expected 'cut_to_gt' or 'cut_to_shorter', got '", name, "'");
}

int64_t EvaluatedLength(int64_t t_gt, int64_t t_pred, LengthPolicy policy,
                        const std::string& what) {
  ETHEAD_CHECK(t_gt > 0, what, ": ground truth has no frames");
  ETHEAD_CHECK(t_pred > 0, what, ": prediction has no frames");
  if (policy == LengthPolicy::kCutToShorter) return std::min(t_gt, t_pred);
  ETHEAD_CHECK(t_pred >= t_gt, what, ": prediction has ", t_pred,
               " frames, fewer than the ground truth's ", t_gt,
               " (predictions are cut to the ground-truth length; use the length policy "
               "'cut_to_shorter' to evaluate on the common prefix)");
  return t_gt;
}

at::Tensor RegionUnion(const std::vector<at::Tensor>& regions) {
  std::vector<int64_t> all;
  for (size_t i = 0; i < regions.size(); ++i) {
    const auto idx = detail::RegionIndices(regions[i], INT64_MAX, StrCat("region ", i));
    all.insert(all.end(), idx.begin(), idx.end());
  }
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  at::Tensor out = at::empty({static_cast<int64_t>(all.size())}, at::kLong);
  std::copy(all.begin(), all.end(), out.data_ptr<int64_t>());
  return out;
}

namespace {

// Checks a (T, V, 3) vertex tensor and returns it as float64.
at::Tensor Vertices(const at::Tensor& v, const std::string& what) {
  ETHEAD_CHECK(v.defined(), what, ": tensor is missing");
  detail::CheckShape(v, {-1, -1, 3}, what + " (T, V, 3)");
  return detail::ToCpuDouble(v, what);
}

int64_t ResolveFrames(int64_t frames, int64_t available, const std::string& what) {
  if (frames < 0) return available;
  ETHEAD_CHECK(frames <= available, what, ": ", frames, " frames asked for, ", available,
               " available");
  return frames;
}

}  // namespace

std::vector<double> MaxSquaredErrorPerFrame(const at::Tensor& gt, const at::Tensor& pred,
                                            const at::Tensor& region, int64_t frames) {
  const at::Tensor g = Vertices(gt, "ground-truth vertices");
  const at::Tensor p = Vertices(pred, "predicted vertices");
  const int64_t v_count = g.size(1);
  ETHEAD_CHECK(p.size(1) == v_count, "predicted vertices have ", p.size(1),
               " vertices, the ground truth ", v_count);
  if (frames < 0) {
    ETHEAD_CHECK(p.size(0) >= g.size(0), "predicted vertices have ", p.size(0),
                 " frames, fewer than the ground truth's ", g.size(0));
  }
  const int64_t t_count = ResolveFrames(frames < 0 ? g.size(0) : frames,
                                        std::min(g.size(0), p.size(0)), "vertex error");
  const auto idx = detail::RegionIndices(region, v_count, "region");
  const double* gp = g.data_ptr<double>();
  const double* pp = p.data_ptr<double>();
  std::vector<double> out(t_count);
  for (int64_t t = 0; t < t_count; ++t) {
    double best = -1.0;
    for (int64_t v : idx) {
      const int64_t o = (t * v_count + v) * 3;
      double d = 0.0;
      for (int k = 0; k < 3; ++k) {
        const double e = gp[o + k] - pp[o + k];
        d += e * e;
      }
      best = std::max(best, d);
    }
    out[t] = best;
  }
  return out;
}

double UpperFaceDynamics(const at::Tensor& vertices, const at::Tensor& templ,
                         const at::Tensor& region, int64_t frames) {
  const at::Tensor x = Vertices(vertices, "vertices");
  ETHEAD_CHECK(templ.defined(), "template: tensor is missing");
  detail::CheckShape(templ, {x.size(1), 3}, "template (V, 3)");
  const at::Tensor tp = detail::ToCpuDouble(templ, "template");
  const int64_t v_count = x.size(1);
  const int64_t t_count = ResolveFrames(frames, x.size(0), "upper-face dynamics");
  ETHEAD_CHECK(t_count > 0, "upper-face dynamics: the sequence has no frames");
  const auto idx = detail::RegionIndices(region, v_count, "region");
  const double* xp = x.data_ptr<double>();
  const double* tpp = tp.data_ptr<double>();
  std::vector<double> d(t_count);
  double sum_sigma = 0.0;
  for (int64_t v : idx) {
    double mean = 0.0;
    for (int64_t t = 0; t < t_count; ++t) {
      double s = 0.0;
      for (int k = 0; k < 3; ++k) {
        const double e = xp[(t * v_count + v) * 3 + k] - tpp[v * 3 + k];
        s += e * e;
      }
      d[t] = s;
      mean += s;
    }
    mean /= static_cast<double>(t_count);
    // Two passes like np.std: the mean first, then the mean squared deviation.
    double var = 0.0;
    for (int64_t t = 0; t < t_count; ++t) var += (d[t] - mean) * (d[t] - mean);
    sum_sigma += std::sqrt(var / static_cast<double>(t_count));
  }
  return sum_sigma / static_cast<double>(idx.size());
}

AccelerationSum AccelerationNorms(const at::Tensor& x, int64_t frames) {
  ETHEAD_CHECK(x.defined(), "acceleration: tensor is missing");
  ETHEAD_CHECK(x.dim() >= 2 && x.size(-1) == 3, "acceleration: expected (T, ..., 3), got ",
               detail::ShapeString(x));
  const int64_t t = ResolveFrames(frames, x.size(0), "acceleration");
  if (t < 3) return {};
  const at::Tensor p = detail::ToCpuDouble(x.narrow(0, 0, t), "acceleration");
  const int64_t points = p.numel() / (t * 3);
  const int64_t frame = points * 3;  // doubles a frame
  const double* xp = p.data_ptr<double>();
  AccelerationSum out;
  for (int64_t f = 0; f + 2 < t; ++f) {
    for (int64_t i = 0; i < points; ++i) {
      double s = 0.0;
      for (int k = 0; k < 3; ++k) {
        const int64_t o = f * frame + i * 3 + k;
        const double a = xp[o + 2 * frame] - 2.0 * xp[o + frame] + xp[o];
        s += a * a;
      }
      out.sum += std::sqrt(s);
    }
  }
  out.terms = (t - 2) * points;
  return out;
}

}  // namespace ethead::metrics
