#include "rotation_util.h"

#include <cmath>

#include "ethead/core/error.h"
#include "tensor_util.h"

namespace ethead::metrics::detail {

Mat3 AxisAngleToMatrix(const double* aa) {
  const double x = aa[0], y = aa[1], z = aa[2];
  const double theta2 = x * x + y * y + z * z;
  const double theta = std::sqrt(theta2);
  double a, b;  // R = I + a K + b K², K = [aa]_x
  if (theta < 1e-6) {
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  const Mat3 k = {0, -z, y, z, 0, -x, -y, x, 0};
  Mat3 r{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double kk = 0.0;
      for (int m = 0; m < 3; ++m) kk += k[i * 3 + m] * k[m * 3 + j];
      r[i * 3 + j] = (i == j ? 1.0 : 0.0) + a * k[i * 3 + j] + b * kk;
    }
  }
  return r;
}

std::vector<Mat3> RotationMatrices(const at::Tensor& rotations, int64_t frames,
                                   const std::string& what) {
  ETHEAD_CHECK(rotations.defined(), what, ": tensor is missing");
  const bool axis_angle = rotations.dim() == 2 && rotations.size(1) == 3;
  const bool matrices = rotations.dim() == 3 && rotations.size(1) == 3 && rotations.size(2) == 3;
  ETHEAD_CHECK(axis_angle || matrices, what,
               ": expected (T, 3) axis-angle or (T, 3, 3) rotation matrices, got ",
               ShapeString(rotations));
  const at::Tensor r = ToCpuDouble(rotations, what);
  int64_t t_count = r.size(0);
  if (frames >= 0) {
    ETHEAD_CHECK(frames <= t_count, what, ": ", frames, " frames asked for, ", t_count,
                 " available");
    t_count = frames;
  }
  const double* p = r.data_ptr<double>();
  std::vector<Mat3> out(t_count);
  for (int64_t t = 0; t < t_count; ++t) {
    if (axis_angle) {
      out[t] = AxisAngleToMatrix(p + t * 3);
    } else {
      for (int i = 0; i < 9; ++i) out[t][i] = p[t * 9 + i];
    }
  }
  return out;
}

double GeodesicAngle(const Mat3& a, const Mat3& b) {
  Mat3 rel{};  // a^T b
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double s = 0.0;
      for (int m = 0; m < 3; ++m) s += a[m * 3 + i] * b[m * 3 + j];
      rel[i * 3 + j] = s;
    }
  }
  const double c = 0.5 * (rel[0] + rel[4] + rel[8] - 1.0);
  const double sx = 0.5 * (rel[7] - rel[5]), sy = 0.5 * (rel[2] - rel[6]),
               sz = 0.5 * (rel[3] - rel[1]);
  return std::atan2(std::sqrt(sx * sx + sy * sy + sz * sz), c);
}

}  // namespace ethead::metrics::detail
