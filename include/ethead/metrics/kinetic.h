// Kinetic features of joint trajectories, exactly as google/aistplusplus_api
// aist_plusplus/features/kinetic.py (with its utils.py) defines them, which is
// what Bailando's FID_k and the head-motion FID of later work are computed on.
//
// For each joint, over i = 1 .. T-1 and a sliding window j = -w .. w:
//   horizontal / vertical kinetic energy: mean over i of |v̄_i|² where v̄_i is
//     the mean of the in-range frame differences p[i+j] - p[i+j-1] divided by
//     the frame time, restricted to the horizontal plane (x, z for up axis y)
//     or to the up axis;
//   energy expenditure: mean over i of |ā_i| where ā_i averages, over in-range
//     j, (v2 - v1) / frame_time with v2 = (p[i+j+1] - p[i+j]) / frame_time and
//     v1 = p[i+j] - p[i+j-1] / frame_time. That last expression is the
//     original code's operator-precedence quirk (only the earlier position is
//     divided); published numbers include it, so it is reproduced here.
// The original returns float32; `float32_output` rounds the same way.
#ifndef ETHEAD_METRICS_KINETIC_H_
#define ETHEAD_METRICS_KINETIC_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "ethead/core/rates.h"

namespace ethead::metrics {

struct KineticOptions {
  double frame_time = 1.0 / kMotionFps;  // seconds per frame (AIST++ itself: 1/60)
  int64_t sliding_window = 2;
  std::string up_axis = "y";  // "y" or "z"
  bool float32_output = true;
};

// Minimum sequence length for which every feature is defined (the energy
// term's window is empty for T < 3, where the original divides by zero).
constexpr int64_t kKineticMinFrames = 3;

// positions (T, J, 3) -> 3·J features ordered joint by joint as
// [horizontal KE, vertical KE, energy expenditure]. Uses the first `frames`
// frames when frames >= 0. Throws for T < kKineticMinFrames.
std::vector<double> KineticFeatures(const at::Tensor& positions, const KineticOptions& options,
                                    int64_t frames = -1);

}  // namespace ethead::metrics

#endif  // ETHEAD_METRICS_KINETIC_H_
