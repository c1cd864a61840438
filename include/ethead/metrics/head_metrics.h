// Head-motion metrics: beat alignment (BA) of head-motion beats and the
// Fréchet distance of AIST++ kinetic features (FID_k).
//
// BA follows DiffPoseTalk's use of Bailando's utils/beat_align_score.py on head
// rotations: the motion speed is the geodesic angle between consecutive head
// rotations, smoothed with scipy.ndimage.gaussian_filter1d (sigma 5 frames,
// truncate 4.0 -> radius 20, mode 'reflect'); beats are its strict local minima
// (scipy.signal.argrelextrema(., np.less)); a beat b scores
// exp(-min_g (b - g)² / (2·3²)) against the nearest reference beat g.
//
// FID_k follows Bailando's utils/metrics_new.py (normalise both feature sets
// with the ground truth's mean and std, covariances with ddof 1, Fréchet
// distance with the real part of sqrtm(Σ1·Σ2) and an ε·I retry) on kinetic
// features computed exactly as google/aistplusplus_api
// aist_plusplus/features/kinetic.py does, quirk included (see kinetic.h).
//
// Rotations are (T, 3) axis-angle in radians or (T, 3, 3) matrices; all
// computation is float64 on the CPU.
#ifndef ETHEAD_METRICS_HEAD_METRICS_H_
#define ETHEAD_METRICS_HEAD_METRICS_H_

#include <ATen/core/Tensor.h>

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <vector>

#include "ethead/metrics/vertex_metrics.h"

namespace ethead::metrics {

// Rotation angle (radians, in [0, π]) between frame t and t+1 for t < T-1.
// rotations (T, 3) axis-angle or (T, 3, 3); returns T-1 values (none for T=1).
// When `frames` >= 0 only the first `frames` frames are used.
std::vector<double> GeodesicSpeed(const at::Tensor& rotations, int64_t frames = -1);

// The head's smoothness: AccelerationNorms of the rotation matrices, each
// matrix's three rows taken as three points (their norms' sum scales with
// jitter like the Frobenius norm). rotations (T, 3) axis-angle or (T, 3, 3).
AccelerationSum RotationAccelerationNorms(const at::Tensor& rotations, int64_t frames = -1);

// scipy.ndimage.gaussian_filter1d(x, sigma, mode='reflect', truncate=truncate)
// for order 0: kernel radius int(truncate·sigma + 0.5), weights
// exp(-x²/(2σ²)) normalised to sum 1, input extended by half-sample symmetric
// reflection (d c b a | a b c d | d c b a), repeated for inputs shorter than
// the radius.
std::vector<double> GaussianFilter1d(const std::vector<double>& x, double sigma,
                                     double truncate = 4.0);

// Indices i with x[i] < x[i-1] and x[i] < x[i+1] (argrelextrema(x, np.less),
// order 1, mode 'clip': the first and last samples never qualify).
std::vector<int64_t> StrictLocalMinima(const std::vector<double>& x);

struct BeatOptions {
  double smoothing_sigma = 5.0;  // frames
  double truncate = 4.0;         // kernel radius = int(truncate·sigma + 0.5) = 20
};

// Head-motion beats of one sequence: strict minima of the smoothed geodesic
// speed, as frame indices of the speed signal. rotations (T, 3) or (T, 3, 3).
std::vector<int64_t> HeadMotionBeats(const at::Tensor& rotations, const BeatOptions& options,
                                     int64_t frames = -1);

// Mean over b in `beats` of exp(-min_{g in reference} (b-g)² / (2·sigma²)).
// Empty when either list is empty (scipy's np.min raises there; the evaluator
// reports and skips such sequences).
std::optional<double> BeatAlignScore(const std::vector<int64_t>& beats,
                                     const std::vector<int64_t>& reference, double sigma = 3.0);

// Principal square root of the product s1·s2 of two symmetric positive
// semi-definite matrices (D, D), as scipy.linalg.sqrtm(s1 @ s2) computes it.
// s1·s2 is similar to the symmetric s1^½ s2 s1^½, so when s1 (or s2) is well
// conditioned the root is s1^½ (s1^½ s2 s1^½)^½ s1^-½ from two symmetric
// eigen-decompositions; otherwise the general eigen-decomposition of the
// product is used (real part kept). May contain non-finite values when the
// product is defective; callers retry with ε·I as Bailando does.
Eigen::MatrixXd SqrtmPsdProduct(const Eigen::MatrixXd& s1, const Eigen::MatrixXd& s2);

// tr sqrtm(s1·s2) = Σ sqrt(max(λ, 0)) over the eigenvalues λ of s1^½ s2 s1^½:
// the quantity the Fréchet distance needs, finite for every finite PSD pair.
double TraceSqrtmPsdProduct(const Eigen::MatrixXd& s1, const Eigen::MatrixXd& s2);

struct FidOptions {
  double eps = 1e-5;       // added to both diagonals when the square root is not finite
  double std_eps = 1e-10;  // added to the ground-truth std in the normalisation
};

struct FidResult {
  double fid = 0.0;
  bool eps_retry = false;  // whether the ε·I retry was needed
};

// Bailando's calc_fid(normalize(gt, pred)): pred (N, D) and gt (M, D) feature
// rows, N, M >= 2. Both sets are z-scored with the ground truth's per-column
// mean and population std (+ std_eps); then
// |μ_p - μ_g|² + tr Σ_p + tr Σ_g - 2 tr sqrtm(Σ_p Σ_g), covariances with ddof 1.
FidResult FidK(const Eigen::MatrixXd& pred, const Eigen::MatrixXd& gt,
               const FidOptions& options = {});

}  // namespace ethead::metrics

#endif  // ETHEAD_METRICS_HEAD_METRICS_H_
