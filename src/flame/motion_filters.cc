#include "ethead/flame/motion_filters.h"

#include <ATen/ATen.h>

#include <array>
#include <cmath>
#include <vector>

#include "ethead/core/error.h"

namespace ethead::flame {
namespace {

using Quat = std::array<double, 4>;  // (w, x, y, z)

at::Tensor AsRows(const at::Tensor& x, int64_t channels, const char* what) {
  ETHEAD_CHECK(x.defined() && x.dim() == 2 && (channels < 0 || x.size(1) == channels), what,
               ": expected a tensor of shape (N, ", channels < 0 ? "C" : std::to_string(channels),
               "), got ", x.defined() ? StrCat(x.sizes()) : std::string("an undefined tensor"));
  ETHEAD_CHECK(x.size(0) > 0, what, ": no rows");
  return x.to(at::kCPU, at::kDouble).contiguous();
}

Quat FromAxisAngle(const double* r) {
  const double t = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  // sin(t/2)/t, with its series below 1e-6 rad.
  const double s = t < 1e-6 ? 0.5 - t * t / 48.0 : std::sin(0.5 * t) / t;
  return {std::cos(0.5 * t), s * r[0], s * r[1], s * r[2]};
}

void ToAxisAngle(Quat q, double* out) {
  if (q[0] < 0)
    for (double& c : q) c = -c;
  const double n = std::sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  const double angle = 2.0 * std::atan2(n, q[0]);
  // angle / sin(angle/2) = angle / n; near zero 2 / w.
  const double k = n < 1e-12 ? 2.0 / q[0] : angle / n;
  for (int i = 0; i < 3; ++i) out[i] = k * q[i + 1];
}

Quat Mul(const Quat& a, const Quat& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
          a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
          a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

Quat Conj(const Quat& q) { return {q[0], -q[1], -q[2], -q[3]}; }

double Dot(const Quat& a, const Quat& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
}

Quat Slerp(const Quat& a, Quat b, double u) {
  double d = Dot(a, b);
  if (d < 0) {
    for (double& c : b) c = -c;
    d = -d;
  }
  Quat out;
  if (d > 1.0 - 1e-12) {  // nearly equal: linear, then normalise
    for (int i = 0; i < 4; ++i) out[i] = a[i] + u * (b[i] - a[i]);
  } else {
    const double theta = std::acos(std::min(1.0, d));
    const double s = std::sin(theta);
    const double wa = std::sin((1 - u) * theta) / s, wb = std::sin(u * theta) / s;
    for (int i = 0; i < 4; ++i) out[i] = wa * a[i] + wb * b[i];
  }
  const double n = std::sqrt(Dot(out, out));
  for (double& c : out) c /= n;
  return out;
}

std::vector<Quat> Quats(const at::Tensor& aa) {
  const double* p = aa.data_ptr<double>();
  std::vector<Quat> q(aa.size(0));
  for (int64_t i = 0; i < aa.size(0); ++i) q[i] = FromAxisAngle(p + 3 * i);
  return q;
}

// Solves the small dense system a x = b (n x n, row-major) by Gaussian
// elimination with partial pivoting; b holds x on return.
void Solve(std::vector<double> a, std::vector<double>& b, int n) {
  for (int c = 0; c < n; ++c) {
    int piv = c;
    for (int r = c + 1; r < n; ++r)
      if (std::abs(a[r * n + c]) > std::abs(a[piv * n + c])) piv = r;
    for (int k = 0; k < n; ++k) std::swap(a[c * n + k], a[piv * n + k]);
    std::swap(b[c], b[piv]);
    for (int r = c + 1; r < n; ++r) {
      const double f = a[r * n + c] / a[c * n + c];
      for (int k = c; k < n; ++k) a[r * n + k] -= f * a[c * n + k];
      b[r] -= f * b[c];
    }
  }
  for (int c = n - 1; c >= 0; --c) {
    for (int k = c + 1; k < n; ++k) b[c] -= a[c * n + k] * b[k];
    b[c] /= a[c * n + c];
  }
}

// The hat matrix rows of a degree-`order` polynomial fit over `window`
// samples: w[o][k] is the weight of sample k in the fit's value at sample o.
std::vector<std::vector<double>> FitWeights(int64_t window, int64_t order) {
  const int m = static_cast<int>(order) + 1;
  const double half = 0.5 * static_cast<double>(window - 1);
  // Normal matrix A^T A of the Vandermonde A[k][j] = (k - half)^j.
  std::vector<double> ata(m * m, 0.0);
  for (int64_t k = 0; k < window; ++k) {
    const double x = static_cast<double>(k) - half;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) ata[i * m + j] += std::pow(x, i + j);
  }
  std::vector<std::vector<double>> w(window, std::vector<double>(window));
  for (int64_t o = 0; o < window; ++o) {
    // Value at o = e(o)^T (A^T A)^-1 A^T y, e(o)_j = (o - half)^j.
    std::vector<double> e(m);
    for (int j = 0; j < m; ++j) e[j] = std::pow(static_cast<double>(o) - half, j);
    Solve(ata, e, m);  // (A^T A) is symmetric: z = (A^T A)^-1 e(o)
    for (int64_t k = 0; k < window; ++k) {
      double s = 0;
      for (int j = 0; j < m; ++j) s += e[j] * std::pow(static_cast<double>(k) - half, j);
      w[o][k] = s;
    }
  }
  return w;
}

}  // namespace

at::Tensor InterpolateRows(const at::Tensor& x, const at::Tensor& positions) {
  const at::Tensor r = AsRows(x, -1, "InterpolateRows");
  const at::Tensor pos = positions.to(at::kCPU, at::kDouble).contiguous().reshape({-1});
  const int64_t n = r.size(0), c = r.size(1), m = pos.size(0);
  at::Tensor out = at::empty({m, c}, r.options());
  const double* src = r.data_ptr<double>();
  const double* p = pos.data_ptr<double>();
  double* dst = out.data_ptr<double>();
  for (int64_t i = 0; i < m; ++i) {
    const double q = std::min(std::max(p[i], 0.0), static_cast<double>(n - 1));
    const int64_t a = std::min(static_cast<int64_t>(std::floor(q)), n - 1);
    const int64_t b = std::min(a + 1, n - 1);
    const double u = q - static_cast<double>(a);
    for (int64_t k = 0; k < c; ++k) dst[i * c + k] = (1 - u) * src[a * c + k] + u * src[b * c + k];
  }
  return out;
}

at::Tensor SlerpRows(const at::Tensor& aa, const at::Tensor& positions) {
  const at::Tensor r = AsRows(aa, 3, "SlerpRows");
  const at::Tensor pos = positions.to(at::kCPU, at::kDouble).contiguous().reshape({-1});
  const std::vector<Quat> q = Quats(r);
  const int64_t n = r.size(0), m = pos.size(0);
  at::Tensor out = at::empty({m, 3}, r.options());
  const double* p = pos.data_ptr<double>();
  double* dst = out.data_ptr<double>();
  for (int64_t i = 0; i < m; ++i) {
    const double t = std::min(std::max(p[i], 0.0), static_cast<double>(n - 1));
    const int64_t a = std::min(static_cast<int64_t>(std::floor(t)), n - 1);
    const int64_t b = std::min(a + 1, n - 1);
    ToAxisAngle(Slerp(q[a], q[b], t - static_cast<double>(a)), dst + 3 * i);
  }
  return out;
}

at::Tensor SavitzkyGolay(const at::Tensor& x, int64_t window, int64_t order) {
  ETHEAD_CHECK(window >= 1 && window % 2 == 1, "Savitzky-Golay window must be odd, got ", window);
  ETHEAD_CHECK(order >= 0 && order < window, "Savitzky-Golay order must be in [0, window), got ",
               order, " for window ", window);
  const at::Tensor r = AsRows(x, -1, "SavitzkyGolay");
  const int64_t t = r.size(0), c = r.size(1);
  int64_t w = std::min(window, t % 2 == 1 ? t : t - 1);
  if (w <= order) return r.clone();
  const auto weights = FitWeights(w, order);
  const int64_t half = w / 2;
  at::Tensor out = at::empty_like(r);
  const double* src = r.data_ptr<double>();
  double* dst = out.data_ptr<double>();
  for (int64_t i = 0; i < t; ++i) {
    const int64_t s = std::min(std::max(i - half, int64_t{0}), t - w);
    const auto& row = weights[i - s];
    for (int64_t k = 0; k < c; ++k) {
      double v = 0;
      for (int64_t j = 0; j < w; ++j) v += row[j] * src[(s + j) * c + k];
      dst[i * c + k] = v;
    }
  }
  return out;
}

at::Tensor MeanRotation(const at::Tensor& aa) {
  const at::Tensor r = AsRows(aa, 3, "MeanRotation");
  const std::vector<Quat> q = Quats(r);
  Quat sum = {0, 0, 0, 0};
  for (const Quat& e : q) {
    const double sign = Dot(e, q[0]) < 0 ? -1.0 : 1.0;
    for (int i = 0; i < 4; ++i) sum[i] += sign * e[i];
  }
  const double n = std::sqrt(Dot(sum, sum));
  for (double& e : sum) e /= n;
  at::Tensor out = at::empty({3}, r.options());
  ToAxisAngle(sum, out.data_ptr<double>());
  return out;
}

at::Tensor SmoothRotations(const at::Tensor& aa, int64_t window, int64_t order) {
  const at::Tensor r = AsRows(aa, 3, "SmoothRotations");
  const at::Tensor mean = MeanRotation(r);
  const Quat q0 = FromAxisAngle(mean.data_ptr<double>());
  const std::vector<Quat> q = Quats(r);
  const int64_t t = r.size(0);
  at::Tensor tangent = at::empty({t, 3}, r.options());
  double* v = tangent.data_ptr<double>();
  for (int64_t i = 0; i < t; ++i) ToAxisAngle(Mul(Conj(q0), q[i]), v + 3 * i);
  const at::Tensor smooth = SavitzkyGolay(tangent, window, order);
  at::Tensor out = at::empty({t, 3}, r.options());
  const double* s = smooth.data_ptr<double>();
  double* dst = out.data_ptr<double>();
  for (int64_t i = 0; i < t; ++i) ToAxisAngle(Mul(q0, FromAxisAngle(s + 3 * i)), dst + 3 * i);
  return out;
}

at::Tensor StepAngles(const at::Tensor& aa) {
  const at::Tensor r = AsRows(aa, 3, "StepAngles");
  const std::vector<Quat> q = Quats(r);
  at::Tensor out = at::zeros({r.size(0)}, r.options());
  double* dst = out.data_ptr<double>();
  for (size_t i = 1; i < q.size(); ++i)
    dst[i] = 2.0 * std::acos(std::min(1.0, std::abs(Dot(q[i - 1], q[i]))));
  return out;
}

at::Tensor RelativeRotation(const at::Tensor& a, const at::Tensor& b) {
  const at::Tensor ra = a.to(at::kCPU, at::kDouble).contiguous();
  const at::Tensor rb = b.to(at::kCPU, at::kDouble).contiguous();
  ETHEAD_CHECK(ra.size(-1) == 3 && rb.size(-1) == 3,
               "RelativeRotation: expected (..., 3) axis-angle, got ", ra.sizes(), " and ",
               rb.sizes());
  const auto shape = at::infer_size(ra.sizes(), rb.sizes());
  const at::Tensor ea = ra.expand(shape).contiguous(), eb = rb.expand(shape).contiguous();
  at::Tensor out = at::empty(shape, ra.options());
  const double *pa = ea.data_ptr<double>(), *pb = eb.data_ptr<double>();
  double* dst = out.data_ptr<double>();
  for (int64_t i = 0; i < out.numel() / 3; ++i)
    ToAxisAngle(Mul(Conj(FromAxisAngle(pa + 3 * i)), FromAxisAngle(pb + 3 * i)), dst + 3 * i);
  return out;
}

}  // namespace ethead::flame
