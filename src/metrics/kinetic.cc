#include "ethead/metrics/kinetic.h"

#include <cmath>

#include "ethead/core/error.h"
#include "tensor_util.h"

namespace ethead::metrics {

std::vector<double> KineticFeatures(const at::Tensor& positions, const KineticOptions& options,
                                    int64_t frames) {
  ETHEAD_CHECK(positions.defined(), "joint positions: tensor is missing");
  detail::CheckShape(positions, {-1, -1, 3}, "joint positions (T, J, 3)");
  ETHEAD_CHECK(options.frame_time > 0.0, "kinetic features: frame_time must be positive, got ",
               options.frame_time);
  ETHEAD_CHECK(options.sliding_window >= 1, "kinetic features: sliding_window must be >= 1, got ",
               options.sliding_window);
  ETHEAD_CHECK(options.up_axis == "y" || options.up_axis == "z",
               "kinetic features: up_axis must be 'y' or 'z', got '", options.up_axis, "'");
  const at::Tensor x = detail::ToCpuDouble(positions, "joint positions");
  int64_t n = x.size(0);
  if (frames >= 0) {
    ETHEAD_CHECK(frames <= n, "joint positions: ", frames, " frames asked for, ", n, " available");
    n = frames;
  }
  ETHEAD_CHECK(n >= kKineticMinFrames, "kinetic features need at least ", kKineticMinFrames,
               " frames, got ", n);
  const int64_t joints = x.size(1);
  const double* p = x.data_ptr<double>();
  const double ft = options.frame_time;
  const int64_t w = options.sliding_window;
  // Horizontal components and the vertical one for the chosen up axis.
  const int h0 = 0, h1 = options.up_axis == "y" ? 2 : 1, up = options.up_axis == "y" ? 1 : 2;
  auto pos = [&](int64_t t, int64_t j, int k) { return p[(t * joints + j) * 3 + k]; };

  std::vector<double> out;
  out.reserve(3 * joints);
  for (int64_t j = 0; j < joints; ++j) {
    double ke_h = 0.0, ke_v = 0.0, energy = 0.0;
    for (int64_t i = 1; i < n; ++i) {
      // calc_average_velocity_{horizontal,vertical}: one shared window sum.
      double v[3] = {0, 0, 0};
      int64_t count = 0;
      for (int64_t s = -w; s <= w; ++s) {
        if (i + s - 1 < 0 || i + s >= n) continue;
        for (int k = 0; k < 3; ++k) v[k] += pos(i + s, j, k) - pos(i + s - 1, j, k);
        ++count;
      }
      const double denom = static_cast<double>(count) * ft;
      const double vh0 = v[h0] / denom, vh1 = v[h1] / denom, vv = v[up] / denom;
      const double speed_h = std::sqrt(vh0 * vh0 + vh1 * vh1);
      const double speed_v = std::abs(vv);
      ke_h += speed_h * speed_h;
      ke_v += speed_v * speed_v;
      // calc_average_acceleration, quirk included: v1 = p[k] - p[k-1] / ft.
      double a[3] = {0, 0, 0};
      int64_t acount = 0;
      for (int64_t s = -w; s <= w; ++s) {
        if (i + s - 1 < 0 || i + s + 1 >= n) continue;
        for (int k = 0; k < 3; ++k) {
          const double v2 = (pos(i + s + 1, j, k) - pos(i + s, j, k)) / ft;
          const double v1 = pos(i + s, j, k) - pos(i + s - 1, j, k) / ft;
          a[k] += (v2 - v1) / ft;
        }
        ++acount;
      }
      const double ac = static_cast<double>(acount);
      energy += std::sqrt((a[0] / ac) * (a[0] / ac) + (a[1] / ac) * (a[1] / ac) +
                          (a[2] / ac) * (a[2] / ac));
    }
    const double m = static_cast<double>(n) - 1.0;
    for (double f : {ke_h / m, ke_v / m, energy / m}) {
      out.push_back(options.float32_output ? static_cast<double>(static_cast<float>(f)) : f);
    }
  }
  return out;
}

}  // namespace ethead::metrics
