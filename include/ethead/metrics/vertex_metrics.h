// Per-sequence building blocks of the facial metrics LVE, EVE and FDD, in the
// convention of CodeTalker's main/cal_metric.py (the code behind the published
// tables): squared L2 distances in the vertices' own unit (metres here), at zero
// head pose. The pooled and averaged values over a test set are formed by
// metrics::Evaluator (evaluator.h); these functions are exposed so that other
// code (validation during training, notebooks) computes exactly the same thing.
//
// Every function takes tensors of any floating dtype on any device and computes
// in float64 on the CPU. Region indices are integer tensors (K) of vertex ids.
#ifndef ETHEAD_METRICS_VERTEX_METRICS_H_
#define ETHEAD_METRICS_VERTEX_METRICS_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

namespace ethead::metrics {

// What to do when a prediction and its ground truth differ in length. The
// field's convention (CodeTalker) cuts the prediction to the ground-truth
// length; a prediction shorter than the ground truth is an error there (the
// arrays no longer line up), and here too unless kCutToShorter is chosen.
enum class LengthPolicy { kCutToGroundTruth, kCutToShorter };

// Parses "cut_to_gt" / "cut_to_shorter"; throws naming the value otherwise.
LengthPolicy ParseLengthPolicy(const std::string& name);

// Number of frames both sequences are evaluated on: t_gt under
// kCutToGroundTruth (throwing when t_pred < t_gt), min(t_gt, t_pred) under
// kCutToShorter. `what` names the sequence in the error.
int64_t EvaluatedLength(int64_t t_gt, int64_t t_pred, LengthPolicy policy, const std::string& what);

// Sorted union of vertex index sets with duplicates removed, e.g. FLAME's
// eye_region ∪ forehead. Inputs (K_i) integer
// tensors; output (K) int64.
at::Tensor RegionUnion(const std::vector<at::Tensor>& regions);

// For each frame t < T: max over region vertices v of ||gt[t,v] - pred[t,v]||²
// (CodeTalker's L2_dis_mouth_max before its mean). gt (T, V, 3), pred (T', V, 3)
// with T' >= T (pred is cut to T; see EvaluatedLength for other policies, which
// the caller applies by passing `frames`), region (K). Returns T (or `frames`)
// values.
std::vector<double> MaxSquaredErrorPerFrame(const at::Tensor& gt, const at::Tensor& pred,
                                            const at::Tensor& region, int64_t frames = -1);

// CodeTalker's per-sequence upper-face dynamics: d(t,v) = ||x[t,v] - template[v]||²,
// σ(v) = population std over t of d(t,v) (numpy's np.std, ddof 0), result =
// mean over region vertices of σ(v). vertices (T, V, 3) (the first `frames`
// frames when frames >= 0), template (V, 3), region (K).
double UpperFaceDynamics(const at::Tensor& vertices, const at::Tensor& templ,
                         const at::Tensor& region, int64_t frames = -1);

// Smoothness: Σ over frame triples t < T − 2 and points p of the Euclidean norm
// ||x[t+2,p] − 2·x[t+1,p] + x[t,p]|| (the acceleration per frame², in the
// points' unit), with the number of terms. x (T, ..., 3): any number of points
// a frame, the last dimension their coordinates; the first `frames` frames when
// frames >= 0. Fewer than 3 frames give {0, 0}. The evaluator pools these sums
// over a set and divides the prediction's mean by the ground truth's.
struct AccelerationSum {
  double sum = 0.0;
  int64_t terms = 0;
};
AccelerationSum AccelerationNorms(const at::Tensor& x, int64_t frames = -1);

}  // namespace ethead::metrics

#endif  // ETHEAD_METRICS_VERTEX_METRICS_H_
