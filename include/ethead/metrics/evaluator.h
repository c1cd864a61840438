// The paper's metrics table over a test set: LVE, EVE, FDD (facial motion, on
// vertices at zero head pose) and BA, FID_k (head motion), with the counts of
// frames and sequences, overall and optionally per emotion.
//
// The Evaluator takes one sequence at a time (ground truth and prediction as
// tensors, so it needs no FLAME model itself), keeps only per-sequence
// reductions, and forms the set-level values in Finish():
//   LVE  = Σ_seq Σ_t max_{v∈lips} ||gt - pred||² / Σ_seq T        (pooled frames)
//   EVE  = the same over eye_region ∪ forehead
//   FDD  = mean_seq |D_gt - D_pred| (signed mean of D_gt - D_pred as an option)
//   BA   = mean over sequences with beats on both sides of BeatAlignScore
//   FID_k = FidK over the sequences' kinetic features (T >= 3)
//   face / head acc. ratio = the prediction's mean acceleration norm over the
//           ground truth's (AccelerationNorms of the face vertices and
//           RotationAccelerationNorms of the head, pooled over the set's frames):
//           1 = as smooth as the data. Not one of the paper's metrics.
// Predictions are cut to the ground-truth length (LengthPolicy).
#ifndef ETHEAD_METRICS_EVALUATOR_H_
#define ETHEAD_METRICS_EVALUATOR_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/core/rates.h"
#include "ethead/flame/regions.h"
#include "ethead/io/npy.h"
#include "ethead/metrics/vertex_metrics.h"

namespace ethead::metrics {

struct MetricsConfig {
  // FDD: CodeTalker averages the signed D_gt - D_pred; the paper (and the
  // issue) says absolute difference. false = absolute (default).
  bool fdd_signed = false;
  // "cut_to_gt" (the field's convention; a shorter prediction is an error) or
  // "cut_to_shorter".
  std::string length_policy = "cut_to_gt";
  double beat_smoothing_sigma = 5.0;  // frames, gaussian_filter1d sigma
  double beat_truncate = 4.0;         // gaussian_filter1d truncate (radius 20)
  double beat_score_sigma = 3.0;      // frames, in exp(-d² / (2σ²))
  // "pred": mean over predicted beats of the distance to the nearest GT beat
  // (the and DiffPoseTalk's reading); "gt": mean over GT beats, the
  // direction of Bailando's BA (music beats as reference).
  std::string beat_average_over = "pred";
  double kinetic_frame_time = 1.0 / kMotionFps;
  int64_t kinetic_sliding_window = 2;
  std::string kinetic_up_axis = "y";
  bool kinetic_float32 = true;  // round features to float32 like kinetic.py
  double fid_eps = 1e-5;
  double fid_std_eps = 1e-10;
  // FID_k over fewer sequences is kept but flagged unreliable (JSON
  // fid_reliable false, a note, † in the table): the Fréchet distance of
  // sample means and covariances of the 9 kinetic features is biased as 1/N
  // (Chong & Forsyth 2020), and per-emotion subsets are small (docs/metrics.md).
  int64_t fid_min_sequences = 25;
  bool per_emotion = false;

  template <typename V>
  void Fields(V& v) {
    v("fdd_signed", fdd_signed);
    v("length_policy", length_policy);
    v("beat_smoothing_sigma", beat_smoothing_sigma);
    v("beat_truncate", beat_truncate);
    v("beat_score_sigma", beat_score_sigma);
    v("beat_average_over", beat_average_over);
    v("kinetic_frame_time", kinetic_frame_time);
    v("kinetic_sliding_window", kinetic_sliding_window);
    v("kinetic_up_axis", kinetic_up_axis);
    v("kinetic_float32", kinetic_float32);
    v("fid_eps", fid_eps);
    v("fid_std_eps", fid_std_eps);
    v("fid_min_sequences", fid_min_sequences);
    v("per_emotion", per_emotion);
  }
  void Validate() const;
};

// The paper's display units of its five metrics (the table's "×1e-5"), in
// table order: LVE 1e-5, EVE 1e-6, FDD 1e-7 (squared metres), BA 1e-1, FID_k 1e-2.
const std::vector<std::pair<std::string, double>>& DisplayUnits();
double DisplayUnit(const std::string& metric);  // throws for another name

// Vertex regions of the facial metrics, as index tensors (K) into the mesh.
struct Regions {
  at::Tensor lips;   // LVE
  at::Tensor upper;  // EVE and FDD: eye_region ∪ forehead, sorted, unique

  // From a regions .npz (FLAME_masks converted): needs `lips`, `eye_region`
  // and `forehead`; errors name the file and the missing member.
  static Regions FromNpz(const io::TensorMap& arrays, const std::string& path);
  // The same from FLAME's loaded regions (flame::FlameRegions).
  static Regions FromFlame(const flame::FlameRegions& regions);
};

// One test sequence. Leave the face tensors undefined to skip LVE/EVE/FDD for
// it, the head tensors to skip BA / FID_k; a set whose sequences all skip a
// metric reports it as null.
struct SequenceSample {
  std::string name;
  std::string emotion;  // "" when unknown; used by per-emotion reports
  // Face: vertices at zero head pose in metres.
  at::Tensor gt_vertices;    // (T, V, 3)
  at::Tensor pred_vertices;  // (T', V, 3)
  at::Tensor templ;          // (V, 3) the subject's neutral template (FDD)
  // Head: rotations (T, 3) axis-angle radians or (T, 3, 3), and the joint
  // trajectories used for FID_k (FLAME jaw and both eyes after skinning with the head pose).
  at::Tensor gt_rotations, pred_rotations;
  at::Tensor gt_joints, pred_joints;  // (T, J, 3)
};

// The metrics of one set of sequences; unset values could not be computed
// (no sequence carried the data, no beats anywhere, fewer than 2 sequences
// for FID), with the reason in `notes`.
struct MetricSet {
  int64_t sequences = 0;
  int64_t frames = 0;  // evaluated frames (after cutting) of all sequences
  int64_t face_sequences = 0, head_sequences = 0;
  std::optional<double> lve, eve, fdd, ba, fid_k;
  int64_t ba_sequences = 0;              // sequences that entered BA
  std::vector<std::string> ba_excluded;  // no beat in GT or prediction
  int64_t fid_sequences = 0;
  bool fid_reliable = true;               // fid_sequences >= MetricsConfig::fid_min_sequences
  std::vector<std::string> fid_excluded;  // shorter than kKineticMinFrames
  bool fid_eps_retry = false;
  // Smoothness: mean acceleration norms (metres / frame² for the vertices,
  // 1 / frame² for the rotation matrices' rows) and their ratio pred / gt,
  // unset without face / head data or when the ground truth does not move.
  std::optional<double> face_acc_gt, face_acc_pred, face_acc_ratio;
  std::optional<double> head_acc_gt, head_acc_pred, head_acc_ratio;
  std::vector<std::string> notes;
};

struct MetricsReport {
  MetricSet all;
  std::map<std::string, MetricSet> per_emotion;  // when config.per_emotion
  MetricsConfig config;

  // Raw values in SI units (squared metres for LVE/EVE/FDD).
  Json ToJson() const;
  // The set's smoothness as the ablation tables read it: {"face_acc_pred",
  // "face_acc_gt", "face_ratio", "head_acc_pred", "head_acc_gt", "head_ratio"}
  // (0 where unset).
  Json SmoothnessJson() const;
  // The paper's table: LVE ×1e-5, EVE ×1e-6, FDD ×1e-7, BA ×1e-1, FID ×1e-2,
  // then the two smoothness ratios; one row for the whole set and one per emotion.
  std::string ToMarkdown() const;
};

class Evaluator {
 public:
  Evaluator(MetricsConfig config, Regions regions);

  // Reduces one sequence; throws naming it on shape or length problems.
  void Add(const SequenceSample& sample);
  int64_t size() const { return static_cast<int64_t>(records_.size()); }

  MetricsReport Finish() const;

 private:
  struct Record {
    std::string name, emotion;
    bool face = false, head = false;
    int64_t frames = 0;
    double lip_sum = 0.0, upper_sum = 0.0;  // Σ_t per-frame maxima
    double d_gt = 0.0, d_pred = 0.0;
    std::vector<int64_t> gt_beats, pred_beats;
    std::vector<double> gt_features, pred_features;  // empty when too short
    AccelerationSum face_acc_gt, face_acc_pred, head_acc_gt, head_acc_pred;
  };
  MetricSet Aggregate(const std::vector<const Record*>& records) const;

  MetricsConfig config_;
  Regions regions_;
  std::vector<Record> records_;
};

}  // namespace ethead::metrics

#endif  // ETHEAD_METRICS_EVALUATOR_H_
