// Private rotation helpers of the metrics component: (T, 3) axis-angle or
// (T, 3, 3) matrices to row-major 3x3 matrices, and the geodesic angle between
// two rotations. Kept here only until ethead/flame's rotations land on main;
// then these go and the flame ones are used.
#ifndef ETHEAD_SRC_METRICS_ROTATION_UTIL_H_
#define ETHEAD_SRC_METRICS_ROTATION_UTIL_H_

#include <ATen/core/Tensor.h>

#include <array>
#include <string>
#include <vector>

namespace ethead::metrics::detail {

using Mat3 = std::array<double, 9>;  // row-major

// Rodrigues' formula; the small-angle branch keeps it accurate near zero.
Mat3 AxisAngleToMatrix(const double* aa);

// (T, 3) axis-angle or (T, 3, 3) matrices -> T matrices (first `frames` when >= 0).
std::vector<Mat3> RotationMatrices(const at::Tensor& rotations, int64_t frames,
                                   const std::string& what);

// Angle of a^T b in [0, π], as atan2(|vee(skew part)|, (tr - 1) / 2): unlike
// acos((tr - 1) / 2) it stays accurate for the small per-frame angles of head motion.
double GeodesicAngle(const Mat3& a, const Mat3& b);

}  // namespace ethead::metrics::detail

#endif  // ETHEAD_SRC_METRICS_ROTATION_UTIL_H_
