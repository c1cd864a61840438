#include "ethead/flame/rotations.h"

#include <ATen/ATen.h>

#include "ethead/core/error.h"

namespace ethead::flame {
namespace {

void CheckLastDims(const at::Tensor& t, std::initializer_list<int64_t> dims, const char* what) {
  const int64_t n = static_cast<int64_t>(dims.size());
  bool ok = t.defined() && t.dim() >= n;
  int64_t i = 0;
  for (int64_t d : dims) {
    if (!ok) break;
    ok = t.size(t.dim() - n + i) == d;
    ++i;
  }
  ETHEAD_CHECK(
      ok, what, ": expected a tensor of shape (..., ",
      n == 1 ? std::to_string(*dims.begin()) : StrCat(*dims.begin(), ", ", *(dims.begin() + 1)),
      "), got ", t.defined() ? StrCat(t.sizes()) : std::string("an undefined tensor"));
}

// Square root with a finite gradient at 0: the argument is clamped to a tiny
// positive value first (its gradient there is zero, not infinite).
at::Tensor SafeSqrt(const at::Tensor& x) {
  const double tiny = x.scalar_type() == at::kDouble ? 1e-300 : 1e-30;
  return at::sqrt(at::clamp_min(x, tiny));
}

// (..., 3) -> (..., 3, 3) cross-product matrix [v]_x.
at::Tensor Skew(const at::Tensor& v) {
  auto x = v.select(-1, 0), y = v.select(-1, 1), z = v.select(-1, 2);
  auto zero = at::zeros_like(x);
  auto shape = v.sizes().vec();
  shape.push_back(3);
  return at::stack({zero, -z, y, z, zero, -x, -y, x, zero}, -1).reshape(shape);
}

at::Tensor Eye3Like(const at::Tensor& ref) { return at::eye(3, ref.options()); }

}  // namespace

at::Tensor AxisAngleToMatrix(const at::Tensor& axis_angle) {
  CheckLastDims(axis_angle, {3}, "AxisAngleToMatrix");
  const at::Tensor& r = axis_angle;
  auto theta2 = (r * r).sum(-1, /*keepdim=*/true).unsqueeze(-1);  // (..., 1, 1)
  // Below this the Taylor series (to theta^4) is exact to rounding.
  const double small = r.scalar_type() == at::kDouble ? 1e-8 : 1e-4;
  auto is_small = theta2 < small;
  auto theta = SafeSqrt(at::where(is_small, at::ones_like(theta2), theta2));
  auto half = theta * 0.5;
  // sin(t)/t and (1 - cos t)/t^2 = 2 sin^2(t/2)/t^2 (no cancellation).
  auto a_big = at::sin(theta) / theta;
  auto sh = at::sin(half) / theta;
  auto b_big = 2.0 * sh * sh;
  auto a_small = 1.0 - theta2 / 6.0 + theta2 * theta2 / 120.0;
  auto b_small = 0.5 - theta2 / 24.0 + theta2 * theta2 / 720.0;
  auto a = at::where(is_small, a_small, a_big);
  auto b = at::where(is_small, b_small, b_big);
  auto k = Skew(r);
  return Eye3Like(r) + a * k + b * at::matmul(k, k);
}

at::Tensor MatrixToQuaternion(const at::Tensor& matrix) {
  CheckLastDims(matrix, {3, 3}, "MatrixToQuaternion");
  auto m = [&](int i, int j) { return matrix.select(-2, i).select(-1, j); };
  auto m00 = m(0, 0), m11 = m(1, 1), m22 = m(2, 2);
  auto q_abs = SafeSqrt(at::stack(
      {1.0 + m00 + m11 + m22, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22},
      -1));  // 4 * (w^2, x^2, y^2, z^2), square-rooted
  auto qa = [&](int i) { return q_abs.select(-1, i); };
  // Four estimates of 4*q_i*q; the one divided by the largest |q_i| is exact.
  auto c0 = at::stack({qa(0) * qa(0), m(2, 1) - m(1, 2), m(0, 2) - m(2, 0), m(1, 0) - m(0, 1)}, -1);
  auto c1 = at::stack({m(2, 1) - m(1, 2), qa(1) * qa(1), m(1, 0) + m(0, 1), m(0, 2) + m(2, 0)}, -1);
  auto c2 = at::stack({m(0, 2) - m(2, 0), m(1, 0) + m(0, 1), qa(2) * qa(2), m(1, 2) + m(2, 1)}, -1);
  auto c3 = at::stack({m(1, 0) - m(0, 1), m(2, 0) + m(0, 2), m(2, 1) + m(1, 2), qa(3) * qa(3)}, -1);
  auto cand = at::stack({c0, c1, c2, c3}, -2) / (2.0 * at::clamp_min(q_abs, 0.1)).unsqueeze(-1);
  auto best = q_abs.argmax(-1, /*keepdim=*/true);  // (..., 1)
  auto idx = best.unsqueeze(-1).expand([&] {
    auto s = cand.sizes().vec();
    s[s.size() - 2] = 1;
    return s;
  }());
  auto q = cand.gather(-2, idx).squeeze(-2);
  q = q / q.norm(2, -1, /*keepdim=*/true);
  return at::where(q.select(-1, 0).unsqueeze(-1) < 0, -q, q);
}

at::Tensor MatrixToAxisAngle(const at::Tensor& matrix) {
  auto q = MatrixToQuaternion(matrix);
  auto w = q.select(-1, 0).unsqueeze(-1);
  auto v = q.slice(-1, 1, 4);
  auto n = SafeSqrt((v * v).sum(-1, true));
  auto angle = 2.0 * at::atan2(n, w);
  // aa = v * angle / sin(angle / 2); sin(a/2)/a -> 1/2 - a^2/48 near zero.
  const double small = 1e-6;
  auto is_small = angle.abs() < small;
  auto safe_angle = at::where(is_small, at::ones_like(angle), angle);
  auto ratio =
      at::where(is_small, 0.5 - angle * angle / 48.0, at::sin(safe_angle * 0.5) / safe_angle);
  return v / ratio;
}

at::Tensor SixDToMatrix(const at::Tensor& six_d) {
  CheckLastDims(six_d, {6}, "SixDToMatrix");
  auto a1 = six_d.slice(-1, 0, 3), a2 = six_d.slice(-1, 3, 6);
  auto b1 = a1 / SafeSqrt((a1 * a1).sum(-1, true));
  auto b2 = a2 - (b1 * a2).sum(-1, true) * b1;
  b2 = b2 / SafeSqrt((b2 * b2).sum(-1, true));
  auto b3 = at::cross(b1, b2, -1);
  return at::stack({b1, b2, b3}, -1);  // columns
}

at::Tensor MatrixToSixD(const at::Tensor& matrix) {
  CheckLastDims(matrix, {3, 3}, "MatrixToSixD");
  return at::cat({matrix.select(-1, 0), matrix.select(-1, 1)}, -1);
}

at::Tensor GeodesicDistance(const at::Tensor& r1, const at::Tensor& r2) {
  CheckLastDims(r1, {3, 3}, "GeodesicDistance");
  CheckLastDims(r2, {3, 3}, "GeodesicDistance");
  auto m = at::matmul(r1.transpose(-1, -2), r2);
  auto e = [&](int i, int j) { return m.select(-2, i).select(-1, j); };
  auto cos = (e(0, 0) + e(1, 1) + e(2, 2) - 1.0) * 0.5;
  auto v = at::stack({e(2, 1) - e(1, 2), e(0, 2) - e(2, 0), e(1, 0) - e(0, 1)}, -1);
  auto sin = 0.5 * SafeSqrt((v * v).sum(-1));
  return at::atan2(sin, cos);
}

at::Tensor MatrixToEuler(const at::Tensor& matrix) {
  CheckLastDims(matrix, {3, 3}, "MatrixToEuler");
  auto m = [&](int i, int j) { return matrix.select(-2, i).select(-1, j); };
  auto pitch = at::atan2(-m(1, 2), SafeSqrt(m(1, 0) * m(1, 0) + m(1, 1) * m(1, 1)));
  auto yaw = at::atan2(m(0, 2), m(2, 2));
  auto roll = at::atan2(m(1, 0), m(1, 1));
  return at::stack({pitch, yaw, roll}, -1);
}

at::Tensor EulerToMatrix(const at::Tensor& pitch_yaw_roll) {
  CheckLastDims(pitch_yaw_roll, {3}, "EulerToMatrix");
  auto p = pitch_yaw_roll.select(-1, 0), y = pitch_yaw_roll.select(-1, 1),
       r = pitch_yaw_roll.select(-1, 2);
  auto axis = [&](const at::Tensor& angle, int k) {
    auto z = at::zeros_like(angle);
    std::vector<at::Tensor> aa = {z, z, z};
    aa[k] = angle;
    return AxisAngleToMatrix(at::stack(aa, -1));
  };
  return at::matmul(at::matmul(axis(y, 1), axis(p, 0)), axis(r, 2));
}

}  // namespace ethead::flame
