// Signal processing on FLAME parameter sequences over time: resampling at
// fractional frame positions (linear for coefficients, slerp for rotations)
// and Savitzky-Golay smoothing (on coefficients directly, on rotations in the
// tangent space at the clip's mean rotation). Used to turn face-tracker fits
// of videos (any frame rate, noisy, with lost frames) into 25 fps training
// sequences (tracking/tracker_import.h). Everything runs in float64 on the CPU;
// inputs of any floating dtype are converted, outputs are float64.
#ifndef ETHEAD_FLAME_MOTION_FILTERS_H_
#define ETHEAD_FLAME_MOTION_FILTERS_H_

#include <ATen/core/Tensor.h>

#include <cstdint>

namespace ethead::flame {

// Linear interpolation of the rows of x (N, C) at fractional row positions
// (M,) (clamped to [0, N - 1]) -> (M, C).
at::Tensor InterpolateRows(const at::Tensor& x, const at::Tensor& positions);

// Spherical linear interpolation of the rotations aa (N, 3) (axis-angle,
// radians) at fractional positions (M,) (clamped to [0, N - 1]) -> (M, 3),
// angles in [0, pi]: between two neighbours the rotation moves at constant
// angular speed along the shorter arc.
at::Tensor SlerpRows(const at::Tensor& aa, const at::Tensor& positions);

// Savitzky-Golay filter along dim 0 of x (T, C) -> (T, C): every sample is the
// value at its position of the least-squares polynomial of degree `order`
// through the `window` samples around it. Near the ends the polynomial is fit
// to the first / last `window` samples (scipy.signal.savgol_filter's default
// mode "interp"). `window` is odd and > order; a clip shorter than `window`
// uses the largest odd window that fits, and is returned unchanged when that
// is not larger than `order`.
at::Tensor SavitzkyGolay(const at::Tensor& x, int64_t window, int64_t order);

// The mean rotation of aa (N, 3): the normalised sum of the unit quaternions,
// each taken on the hemisphere of the first -> (3,) axis-angle.
at::Tensor MeanRotation(const at::Tensor& aa);

// Savitzky-Golay smoothing of rotations aa (T, 3): log map at the mean
// rotation R0 (v_t = log(R0^T R_t)), SavitzkyGolay on v, exp map back
// (R0 exp(v_t)) -> (T, 3) axis-angle. Exact for head rotations within
// pi of their mean.
at::Tensor SmoothRotations(const at::Tensor& aa, int64_t window, int64_t order);

// Rotation speed between consecutive rows of aa (N, 3): the angle of
// R_{i-1}^T R_i in radians -> (N,), 0 for row 0.
at::Tensor StepAngles(const at::Tensor& aa);

// a (..., 3), b (..., 3) axis-angle -> the axis-angle of R(a)^T R(b) (...,
// 3): b relative to a.
at::Tensor RelativeRotation(const at::Tensor& a, const at::Tensor& b);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_MOTION_FILTERS_H_
