// Rotation representations used around FLAME: axis-angle (what sequence files
// store), 3x3 matrices (what skinning consumes), the continuous 6D form of
// Zhou et al. 2019 (what networks predict), the geodesic distance between
// rotations (a loss) and Euler angles (for plots). Every function works on
// arbitrary leading batch dimensions, on any device and dtype, and is
// differentiable with finite gradients everywhere, including the rotation
// angles 0 and pi where the textbook formulas divide by zero.
#ifndef ETHEAD_FLAME_ROTATIONS_H_
#define ETHEAD_FLAME_ROTATIONS_H_

#include <ATen/core/Tensor.h>

namespace ethead::flame {

// Rodrigues' formula. axis_angle (..., 3), radians -> (..., 3, 3). Near zero
// angle sin(t)/t and (1-cos t)/t^2 switch to their Taylor series.
at::Tensor AxisAngleToMatrix(const at::Tensor& axis_angle);

// Inverse of AxisAngleToMatrix, angle in [0, pi]. matrix (..., 3, 3) ->
// (..., 3), through a unit quaternion (Shepperd's largest-pivot choice), so it
// is accurate near 0 and near pi.
at::Tensor MatrixToAxisAngle(const at::Tensor& matrix);

// Unit quaternions (w, x, y, z), w >= 0. matrix (..., 3, 3) -> (..., 4).
at::Tensor MatrixToQuaternion(const at::Tensor& matrix);

// Zhou et al. 2019: the 6D form is the first two columns of the matrix,
// stored as (R00, R10, R20, R01, R11, R21). Any 6-vector maps to a rotation by
// Gram-Schmidt of those two columns; the third is their cross product.
// six_d (..., 6) -> (..., 3, 3).
at::Tensor SixDToMatrix(const at::Tensor& six_d);
// matrix (..., 3, 3) -> (..., 6).
at::Tensor MatrixToSixD(const at::Tensor& matrix);

// Angle of R1^T R2 in [0, pi], as atan2(|sin|, cos) from the skew and trace
// parts, with a clamped norm so that the gradient is finite (zero) at 0 and
// at pi. r1, r2 (..., 3, 3), broadcastable -> (...).
at::Tensor GeodesicDistance(const at::Tensor& r1, const at::Tensor& r2);

// Head-pose Euler angles for a y-up, z-forward head (FLAME's frame):
// R = Ry(yaw) * Rx(pitch) * Rz(roll), pitch in [-pi/2, pi/2].
// matrix (..., 3, 3) -> (..., 3) as (pitch, yaw, roll) in radians.
at::Tensor MatrixToEuler(const at::Tensor& matrix);
// (..., 3) as (pitch, yaw, roll) -> (..., 3, 3).
at::Tensor EulerToMatrix(const at::Tensor& pitch_yaw_roll);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_ROTATIONS_H_
