#include "ethead/metrics/head_metrics.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

#include "ethead/core/error.h"
#include "ethead/flame/rotations.h"
#include "tensor_util.h"

namespace ethead::metrics {

namespace {
// Rotations (T, 3) axis-angle or (T, 3, 3) as float64 CPU matrices, the first
// `frames` frames when frames >= 0.
at::Tensor RotationMatrices(const at::Tensor& rotations, int64_t frames) {
  ETHEAD_CHECK(rotations.defined(), "rotations: tensor is missing");
  const bool axis_angle = rotations.dim() == 2 && rotations.size(1) == 3;
  const bool matrices = rotations.dim() == 3 && rotations.size(1) == 3 && rotations.size(2) == 3;
  ETHEAD_CHECK(axis_angle || matrices,
               "rotations: expected (T, 3) axis-angle or (T, 3, 3) rotation matrices, got ",
               detail::ShapeString(rotations));
  at::Tensor r = detail::ToCpuDouble(rotations, "rotations");
  if (frames >= 0) {
    ETHEAD_CHECK(frames <= r.size(0), "rotations: ", frames, " frames asked for, ", r.size(0),
                 " available");
    r = r.slice(0, 0, frames);
  }
  return axis_angle && r.size(0) > 0 ? flame::AxisAngleToMatrix(r) : r;
}
}  // namespace

std::vector<double> GeodesicSpeed(const at::Tensor& rotations, int64_t frames) {
  const at::Tensor r = RotationMatrices(rotations, frames);
  if (r.size(0) < 2) return {};
  const int64_t t = r.size(0);
  const at::Tensor angle =
      flame::GeodesicDistance(r.slice(0, 0, t - 1), r.slice(0, 1, t)).contiguous();
  const double* p = angle.data_ptr<double>();
  return std::vector<double>(p, p + angle.numel());
}

AccelerationSum RotationAccelerationNorms(const at::Tensor& rotations, int64_t frames) {
  return AccelerationNorms(RotationMatrices(rotations, frames));
}

std::vector<double> GaussianFilter1d(const std::vector<double>& x, double sigma, double truncate) {
  ETHEAD_CHECK(sigma > 0.0, "gaussian filter: sigma must be positive, got ", sigma);
  ETHEAD_CHECK(truncate > 0.0, "gaussian filter: truncate must be positive, got ", truncate);
  const int64_t n = static_cast<int64_t>(x.size());
  if (n == 0) return {};
  // scipy: radius = int(truncate * sd + 0.5); phi = exp(-0.5 / sigma² · k²) / sum.
  const int64_t radius = static_cast<int64_t>(truncate * sigma + 0.5);
  std::vector<double> w(2 * radius + 1);
  double sum = 0.0;
  for (int64_t k = -radius; k <= radius; ++k) {
    w[k + radius] = std::exp(-0.5 / (sigma * sigma) * static_cast<double>(k * k));
    sum += w[k + radius];
  }
  for (double& v : w) v /= sum;
  // 'reflect' (half-sample symmetric) is periodic with period 2n.
  auto at = [&](int64_t i) {
    int64_t m = i % (2 * n);
    if (m < 0) m += 2 * n;
    if (m >= n) m = 2 * n - 1 - m;
    return x[m];
  };
  std::vector<double> out(n);
  for (int64_t i = 0; i < n; ++i) {
    double s = 0.0;
    for (int64_t k = -radius; k <= radius; ++k) s += w[k + radius] * at(i + k);
    out[i] = s;
  }
  return out;
}

std::vector<int64_t> StrictLocalMinima(const std::vector<double>& x) {
  std::vector<int64_t> out;
  for (size_t i = 1; i + 1 < x.size(); ++i) {
    if (x[i] < x[i - 1] && x[i] < x[i + 1]) out.push_back(static_cast<int64_t>(i));
  }
  return out;
}

std::vector<int64_t> HeadMotionBeats(const at::Tensor& rotations, const BeatOptions& options,
                                     int64_t frames) {
  return StrictLocalMinima(GaussianFilter1d(GeodesicSpeed(rotations, frames),
                                            options.smoothing_sigma, options.truncate));
}

std::optional<double> BeatAlignScore(const std::vector<int64_t>& beats,
                                     const std::vector<int64_t>& reference, double sigma) {
  if (beats.empty() || reference.empty()) return std::nullopt;
  double total = 0.0;
  for (int64_t b : beats) {
    double best = std::numeric_limits<double>::infinity();
    for (int64_t g : reference) {
      const double d = static_cast<double>(b - g);
      best = std::min(best, d * d);
    }
    total += std::exp(-best / (2.0 * sigma * sigma));
  }
  return total / static_cast<double>(beats.size());
}

namespace {

struct SymmetricRoot {
  Eigen::MatrixXd root, inverse_root;
  bool well_conditioned = false;
};

// s^½ (eigenvalues clamped at 0) and, when the smallest eigenvalue is not
// negligible against the largest, s^-½.
SymmetricRoot RootOf(const Eigen::MatrixXd& s) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (s + s.transpose()));
  ETHEAD_CHECK(es.info() == Eigen::Success, "sqrtm: symmetric eigen-decomposition failed");
  const Eigen::VectorXd l = es.eigenvalues();
  const Eigen::MatrixXd& u = es.eigenvectors();
  SymmetricRoot r;
  const Eigen::VectorXd sq = l.cwiseMax(0.0).cwiseSqrt();
  r.root = u * sq.asDiagonal() * u.transpose();
  const double lmax = l.maxCoeff(), lmin = l.minCoeff();
  r.well_conditioned = lmax > 0.0 && lmin > 1e-10 * lmax;
  if (r.well_conditioned) r.inverse_root = u * sq.cwiseInverse().asDiagonal() * u.transpose();
  return r;
}

Eigen::MatrixXd SymmetricSqrt(const Eigen::MatrixXd& m) { return RootOf(m).root; }

void CheckPair(const Eigen::MatrixXd& s1, const Eigen::MatrixXd& s2) {
  ETHEAD_CHECK(s1.rows() == s1.cols() && s2.rows() == s2.cols() && s1.rows() == s2.rows(),
               "sqrtm: expected two square matrices of one size, got (", s1.rows(), ", ", s1.cols(),
               ") and (", s2.rows(), ", ", s2.cols(), ")");
}

}  // namespace

Eigen::MatrixXd SqrtmPsdProduct(const Eigen::MatrixXd& s1, const Eigen::MatrixXd& s2) {
  CheckPair(s1, s2);
  if (!s1.allFinite() || !s2.allFinite()) {
    return Eigen::MatrixXd::Constant(s1.rows(), s1.cols(),
                                     std::numeric_limits<double>::quiet_NaN());
  }
  const SymmetricRoot r1 = RootOf(s1);
  if (r1.well_conditioned) {
    // (s1^½ M^½ s1^-½)² = s1^½ M s1^-½ = s1 s2 with M = s1^½ s2 s1^½ (PSD).
    return r1.root * SymmetricSqrt(r1.root * s2 * r1.root) * r1.inverse_root;
  }
  const SymmetricRoot r2 = RootOf(s2);
  if (r2.well_conditioned) {
    // (s2^-½ N^½ s2^½)² = s2^-½ N s2^½ = s1 s2 with N = s2^½ s1 s2^½.
    return r2.inverse_root * SymmetricSqrt(r2.root * s1 * r2.root) * r2.root;
  }
  // Both singular: the product is diagonalisable in the cases that matter;
  // V diag(√λ) V⁻¹ with the principal complex root, real part kept.
  Eigen::EigenSolver<Eigen::MatrixXd> es(s1 * s2);
  if (es.info() != Eigen::Success) {
    return Eigen::MatrixXd::Constant(s1.rows(), s1.cols(),
                                     std::numeric_limits<double>::quiet_NaN());
  }
  const Eigen::MatrixXcd v = es.eigenvectors();
  Eigen::VectorXcd l = es.eigenvalues();
  for (Eigen::Index i = 0; i < l.size(); ++i) l[i] = std::sqrt(l[i]);
  const Eigen::MatrixXcd x = v * l.asDiagonal() * v.inverse();
  return x.real();
}

double TraceSqrtmPsdProduct(const Eigen::MatrixXd& s1, const Eigen::MatrixXd& s2) {
  CheckPair(s1, s2);
  const Eigen::MatrixXd r = RootOf(s1).root;
  const Eigen::MatrixXd m = r * s2 * r;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (m + m.transpose()),
                                                    Eigen::EigenvaluesOnly);
  ETHEAD_CHECK(es.info() == Eigen::Success, "sqrtm: symmetric eigen-decomposition failed");
  return es.eigenvalues().cwiseMax(0.0).cwiseSqrt().sum();
}

FidResult FidK(const Eigen::MatrixXd& pred, const Eigen::MatrixXd& gt, const FidOptions& options) {
  ETHEAD_CHECK(pred.cols() == gt.cols(), "FID: predicted features have ", pred.cols(),
               " columns, the ground truth's ", gt.cols());
  ETHEAD_CHECK(pred.rows() >= 2 && gt.rows() >= 2,
               "FID: needs at least 2 sequences on each side (covariances with ddof 1), got ",
               pred.rows(), " predicted and ", gt.rows(), " ground-truth");
  ETHEAD_CHECK(pred.allFinite() && gt.allFinite(), "FID: features contain NaN or Inf");
  // Bailando's normalize(gt, pred): the ground truth's mean and population std.
  const Eigen::RowVectorXd mean = gt.colwise().mean();
  const Eigen::RowVectorXd std =
      ((gt.rowwise() - mean).array().square().colwise().sum() / static_cast<double>(gt.rows()))
          .sqrt();
  const Eigen::RowVectorXd scale = (std.array() + options.std_eps).inverse();
  const Eigen::MatrixXd p = (pred.rowwise() - mean).array().rowwise() * scale.array();
  const Eigen::MatrixXd g = (gt.rowwise() - mean).array().rowwise() * scale.array();

  auto moments = [](const Eigen::MatrixXd& x, Eigen::RowVectorXd* mu, Eigen::MatrixXd* cov) {
    *mu = x.colwise().mean();
    const Eigen::MatrixXd c = x.rowwise() - *mu;
    *cov = c.transpose() * c / static_cast<double>(x.rows() - 1);
  };
  Eigen::RowVectorXd mu1, mu2;
  Eigen::MatrixXd s1, s2;
  moments(p, &mu1, &s1);
  moments(g, &mu2, &s2);
  FidResult result;
  double tr = TraceSqrtmPsdProduct(s1, s2);
  if (!std::isfinite(tr)) {
    // Bailando: "product might be almost singular", add eps to the diagonals.
    const Eigen::MatrixXd off = Eigen::MatrixXd::Identity(s1.rows(), s1.cols()) * options.eps;
    tr = TraceSqrtmPsdProduct(s1 + off, s2 + off);
    result.eps_retry = true;
  }
  ETHEAD_CHECK(std::isfinite(tr), "FID: matrix square root is not finite even with eps ",
               options.eps);
  result.fid = (mu1 - mu2).squaredNorm() + s1.trace() + s2.trace() - 2.0 * tr;
  return result;
}

}  // namespace ethead::metrics
