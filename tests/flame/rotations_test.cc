// Rotations against independent formulas: the matrix exponential of the
// skew matrix (at::linalg_matrix_exp), orthonormality, known angles. The
// closeness bounds are absolute (rtol 0): rotation matrix entries are at most
// 1 in magnitude and angles at most pi, so they are relative bounds already.
#include "ethead/flame/rotations.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "ethead/core/error.h"

namespace ethead::flame {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Rows of three doubles -> (N, 3).
at::Tensor Rows(std::vector<double> v) { return at::tensor(v, at::kDouble).reshape({-1, 3}); }

at::Tensor SkewRef(const at::Tensor& r) {  // (N, 3) -> (N, 3, 3)
  at::Tensor k = at::zeros({r.size(0), 3, 3}, r.options());
  k.select(1, 0).select(1, 1).copy_(-r.select(1, 2));
  k.select(1, 0).select(1, 2).copy_(r.select(1, 1));
  k.select(1, 1).select(1, 0).copy_(r.select(1, 2));
  k.select(1, 1).select(1, 2).copy_(-r.select(1, 0));
  k.select(1, 2).select(1, 0).copy_(-r.select(1, 1));
  k.select(1, 2).select(1, 1).copy_(r.select(1, 0));
  return k;
}

// Axis-angle vectors with angles spread over [0, pi), plus tiny and zero ones.
at::Tensor TestVectors() {
  at::manual_seed(1);
  at::Tensor axis = at::randn({64, 3}, at::kDouble);
  axis = axis / axis.norm(2, 1, true);
  at::Tensor angle = at::rand({64, 1}, at::kDouble) * (kPi - 1e-3);
  at::Tensor special = at::tensor({0.0, 1e-12, 1e-7, 1e-4, 0.5, 3.1, kPi - 1e-6}, at::kDouble);
  return at::cat({axis * angle, axis.slice(0, 0, 7) * special.unsqueeze(1)});
}

TEST(Rotations, AxisAngleMatchesMatrixExponential) {
  at::Tensor r = TestVectors();
  at::Tensor got = AxisAngleToMatrix(r);
  at::Tensor want = at::linalg_matrix_exp(SkewRef(r));
  EXPECT_ALLCLOSE(got, want, 1e-12, 0.0);
  // float32 keeps the small angles accurate too (no 1 - cos cancellation).
  at::Tensor got32 = AxisAngleToMatrix(r.to(at::kFloat)).to(at::kDouble);
  EXPECT_ALLCLOSE(got32, want, 1e-6, 0.0);
}

TEST(Rotations, AxisAngleRoundTrip) {
  at::Tensor r = TestVectors();
  at::Tensor back = MatrixToAxisAngle(AxisAngleToMatrix(r));
  EXPECT_ALLCLOSE(back, r, 1e-9, 0.0);
  // Near pi the axis sign is ambiguous; compare the rotations instead.
  at::Tensor near_pi = Rows({0.0, 0.0, kPi, kPi / std::sqrt(2.0), kPi / std::sqrt(2.0), 0.0});
  at::Tensor m = AxisAngleToMatrix(near_pi);
  EXPECT_ALLCLOSE(AxisAngleToMatrix(MatrixToAxisAngle(m)), m, 1e-9, 0.0);
  EXPECT_NEAR(MatrixToAxisAngle(m).norm(2, -1).min().item<double>(), kPi, 1e-9);
}

TEST(Rotations, GradientsFiniteAtZero) {
  at::Tensor r = at::zeros({2, 3}, at::kDouble).requires_grad_(true);
  at::Tensor w = at::randn({2, 3, 3}, at::kDouble);
  (AxisAngleToMatrix(r) * w).sum().backward();
  ASSERT_TRUE(r.grad().defined());
  EXPECT_TRUE(at::isfinite(r.grad()).all().item<bool>());
  // At zero d(R)/d(r) is the skew generator: d/dr_x sum(W * R) = W21 - W12.
  EXPECT_NEAR(r.grad()[0][0].item<double>(), (w[0][2][1] - w[0][1][2]).item<double>(), 1e-12);

  at::Tensor m = at::eye(3, at::kDouble).unsqueeze(0).repeat({2, 1, 1}).requires_grad_(true);
  MatrixToAxisAngle(m).sum().backward();
  EXPECT_TRUE(at::isfinite(m.grad()).all().item<bool>());
}

TEST(Rotations, SixDRoundTripAndNoise) {
  at::Tensor rot = AxisAngleToMatrix(TestVectors());
  at::Tensor six = MatrixToSixD(rot);
  ASSERT_EQ(six.size(-1), 6);
  EXPECT_ALLCLOSE(SixDToMatrix(six), rot, 1e-12, 0.0);
  // The columns are the first two columns of the matrix.
  EXPECT_TRUE(at::allclose(six.slice(-1, 0, 3), rot.select(-1, 0)));
  EXPECT_TRUE(at::allclose(six.slice(-1, 3, 6), rot.select(-1, 1)));
  // Noisy and scaled 6D still maps to a rotation close to the clean one.
  at::manual_seed(2);
  at::Tensor noisy = six * 1.7 + 0.02 * at::randn_like(six);
  at::Tensor r2 = SixDToMatrix(noisy);
  at::Tensor should_be_i = at::matmul(r2.transpose(-1, -2), r2);
  EXPECT_ALLCLOSE(should_be_i, at::eye(3, at::kDouble).expand_as(should_be_i), 1e-12, 0.0);
  EXPECT_ALLCLOSE(at::linalg_det(r2), at::ones({r2.size(0)}, at::kDouble), 1e-12, 0.0);
  EXPECT_LT(GeodesicDistance(rot, r2).max().item<double>(), 0.05);
  EXPECT_GT(GeodesicDistance(rot, r2).max().item<double>(), 1e-4);  // the noise did something
}

TEST(Rotations, GeodesicDistanceIsTheAngle) {
  at::manual_seed(3);
  at::Tensor base = AxisAngleToMatrix(at::randn({9, 3}, at::kDouble));
  at::Tensor axis = at::randn({9, 3}, at::kDouble);
  axis = axis / axis.norm(2, 1, true);
  at::Tensor angle =
      at::tensor({0.0, 1e-8, 1e-4, 0.3, 1.0, 2.0, 3.0, kPi - 1e-7, kPi}, at::kDouble);
  at::Tensor other = at::matmul(base, AxisAngleToMatrix(axis * angle.unsqueeze(1)));
  at::Tensor d = GeodesicDistance(base, other);
  EXPECT_ALLCLOSE(d, angle, 1e-7, 0.0);
  // acos((tr - 1) / 2) agrees away from the ends.
  at::Tensor tr = at::matmul(base.transpose(-1, -2), other).diagonal(0, -2, -1).sum(-1);
  at::Tensor ref = at::acos(((tr - 1) / 2).clamp(-1, 1));
  EXPECT_ALLCLOSE(d.slice(0, 3, 7), ref.slice(0, 3, 7), 1e-9, 0.0);
}

TEST(Rotations, GeodesicGradientsFiniteAtZeroAndPi) {
  at::Tensor base = AxisAngleToMatrix(Rows({0.3, -0.2, 0.5}));
  at::Tensor flip = AxisAngleToMatrix(Rows({0.0, kPi, 0.0}));
  for (const at::Tensor& other : {base.clone(), at::matmul(base, flip)}) {
    at::Tensor a = base.clone().requires_grad_(true);
    at::Tensor b = other.clone().requires_grad_(true);
    GeodesicDistance(a, b).sum().backward();
    EXPECT_TRUE(at::isfinite(a.grad()).all().item<bool>());
    EXPECT_TRUE(at::isfinite(b.grad()).all().item<bool>());
  }
  // Through 6D too (what a network would train).
  at::Tensor six = MatrixToSixD(base).clone().requires_grad_(true);
  GeodesicDistance(SixDToMatrix(six), base).sum().backward();
  EXPECT_TRUE(at::isfinite(six.grad()).all().item<bool>());
}

TEST(Rotations, EulerAngles) {
  at::manual_seed(4);
  at::Tensor pyr =
      (at::rand({32, 3}, at::kDouble) * 2 - 1) * at::tensor({1.4, 3.0, 3.0}, at::kDouble);
  at::Tensor m = EulerToMatrix(pyr);
  EXPECT_ALLCLOSE(MatrixToEuler(m), pyr, 1e-10, 0.0);
  // Single-axis angles are rotations about x (pitch), y (yaw), z (roll).
  at::Tensor e = Rows({0.4, 0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 0.0, 0.4});
  at::Tensor axes = at::eye(3, at::kDouble) * 0.4;
  EXPECT_ALLCLOSE(EulerToMatrix(e), at::linalg_matrix_exp(SkewRef(axes)), 1e-12, 0.0);
  // Composition order: R = Ry(yaw) Rx(pitch) Rz(roll).
  at::Tensor one = at::tensor({0.2, -0.5, 0.7}, at::kDouble);
  at::Tensor want = at::matmul(at::matmul(at::linalg_matrix_exp(SkewRef(Rows({0.0, -0.5, 0.0})))[0],
                                          at::linalg_matrix_exp(SkewRef(Rows({0.2, 0.0, 0.0})))[0]),
                               at::linalg_matrix_exp(SkewRef(Rows({0.0, 0.0, 0.7})))[0]);
  EXPECT_ALLCLOSE(EulerToMatrix(one), want, 1e-12, 0.0);
}

TEST(Rotations, BadShapesThrow) {
  EXPECT_THROW(AxisAngleToMatrix(at::zeros({4, 2})), Error);
  EXPECT_THROW(SixDToMatrix(at::zeros({4, 5})), Error);
  EXPECT_THROW(GeodesicDistance(at::zeros({3, 3}), at::zeros({3, 4})), Error);
}

}  // namespace
}  // namespace ethead::flame
