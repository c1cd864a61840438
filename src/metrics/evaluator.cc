#include "ethead/metrics/evaluator.h"

#include <cmath>
#include <cstdio>

#include "ethead/core/error.h"
#include "ethead/metrics/head_metrics.h"
#include "ethead/metrics/kinetic.h"
#include "ethead/metrics/vertex_metrics.h"
#include "tensor_util.h"

namespace ethead::metrics {

void MetricsConfig::Validate() const {
  ParseLengthPolicy(length_policy);
  ETHEAD_CHECK(beat_smoothing_sigma > 0, "beat_smoothing_sigma must be positive, got ",
               beat_smoothing_sigma);
  ETHEAD_CHECK(beat_truncate > 0, "beat_truncate must be positive, got ", beat_truncate);
  ETHEAD_CHECK(beat_score_sigma > 0, "beat_score_sigma must be positive, got ", beat_score_sigma);
  ETHEAD_CHECK(beat_average_over == "pred" || beat_average_over == "gt",
               "beat_average_over must be 'pred' or 'gt', got '", beat_average_over, "'");
  ETHEAD_CHECK(kinetic_frame_time > 0, "kinetic_frame_time must be positive, got ",
               kinetic_frame_time);
  ETHEAD_CHECK(kinetic_sliding_window >= 1, "kinetic_sliding_window must be >= 1, got ",
               kinetic_sliding_window);
  ETHEAD_CHECK(kinetic_up_axis == "y" || kinetic_up_axis == "z",
               "kinetic_up_axis must be 'y' or 'z', got '", kinetic_up_axis, "'");
  ETHEAD_CHECK(fid_eps >= 0 && fid_std_eps >= 0, "fid_eps and fid_std_eps must be >= 0");
  ETHEAD_CHECK(fid_min_sequences >= 2, "fid_min_sequences must be >= 2, got ", fid_min_sequences);
}

const std::vector<std::pair<std::string, double>>& DisplayUnits() {
  static const std::vector<std::pair<std::string, double>> u = {
      {"lve", 1e-5}, {"eve", 1e-6}, {"fdd", 1e-7}, {"ba", 1e-1}, {"fid_k", 1e-2}};
  return u;
}

double DisplayUnit(const std::string& metric) {
  for (const auto& [name, unit] : DisplayUnits())
    if (name == metric) return unit;
  ETHEAD_FAIL("no display unit for metric '", metric, "'");
}

Regions Regions::FromFlame(const flame::FlameRegions& r) {
  return {r.Get("lips"), r.Union({"eye_region", "forehead"})};
}

Regions Regions::FromNpz(const io::TensorMap& arrays, const std::string& path) {
  Regions r;
  r.lips = io::NpzGet(arrays, "lips", path, 1);
  r.upper = WithContext(StrCat("regions '", path, "'"), [&] {
    return RegionUnion(
        {io::NpzGet(arrays, "eye_region", path, 1), io::NpzGet(arrays, "forehead", path, 1)});
  });
  WithContext(StrCat("regions '", path, "' member 'lips'"),
              [&] { RegionUnion({r.lips}); });  // integer, non-negative, non-empty
  return r;
}

Evaluator::Evaluator(MetricsConfig config, Regions regions)
    : config_(std::move(config)), regions_(std::move(regions)) {
  config_.Validate();
  ETHEAD_CHECK(regions_.lips.defined() && regions_.upper.defined(),
               "metrics: the lips and upper-face regions are required");
}

void Evaluator::Add(const SequenceSample& s) {
  const std::string what = StrCat("sequence '", s.name, "'");
  WithContext(what, [&] {
    const LengthPolicy policy = ParseLengthPolicy(config_.length_policy);
    Record r;
    r.name = s.name;
    r.emotion = s.emotion;
    r.face = s.gt_vertices.defined() || s.pred_vertices.defined();
    r.head = s.gt_rotations.defined() || s.pred_rotations.defined() || s.gt_joints.defined() ||
             s.pred_joints.defined();
    ETHEAD_CHECK(r.face || r.head, "neither face nor head data given");
    if (r.face) {
      ETHEAD_CHECK(s.gt_vertices.defined() && s.pred_vertices.defined() && s.templ.defined(),
                   "face metrics need ground-truth vertices, predicted vertices and the template");
      ETHEAD_CHECK(s.gt_vertices.dim() == 3 && s.pred_vertices.dim() == 3,
                   "vertices must be (T, V, 3)");
      const int64_t t =
          EvaluatedLength(s.gt_vertices.size(0), s.pred_vertices.size(0), policy, "vertices");
      r.frames = t;
      // float64 on the CPU once; the per-metric functions then use these as they are.
      const at::Tensor gt = detail::ToCpuDouble(s.gt_vertices, "ground-truth vertices");
      const at::Tensor pred = detail::ToCpuDouble(s.pred_vertices, "predicted vertices");
      for (double v : MaxSquaredErrorPerFrame(gt, pred, regions_.lips, t)) r.lip_sum += v;
      for (double v : MaxSquaredErrorPerFrame(gt, pred, regions_.upper, t)) r.upper_sum += v;
      r.d_gt = UpperFaceDynamics(gt, s.templ, regions_.upper, t);
      r.d_pred = UpperFaceDynamics(pred, s.templ, regions_.upper, t);
      r.face_acc_gt = AccelerationNorms(gt, t);
      r.face_acc_pred = AccelerationNorms(pred, t);
    }
    if (r.head) {
      ETHEAD_CHECK(s.gt_rotations.defined() && s.pred_rotations.defined() &&
                       s.gt_joints.defined() && s.pred_joints.defined(),
                   "head metrics need ground-truth and predicted rotations and joints");
      ETHEAD_CHECK(s.gt_rotations.dim() >= 1 && s.pred_rotations.dim() >= 1 &&
                       s.gt_joints.dim() == 3 && s.pred_joints.dim() == 3,
                   "rotations must be (T, 3) or (T, 3, 3), joints (T, J, 3)");
      const int64_t t =
          EvaluatedLength(s.gt_rotations.size(0), s.pred_rotations.size(0), policy, "rotations");
      ETHEAD_CHECK(s.gt_joints.size(0) == s.gt_rotations.size(0), "ground-truth joints have ",
                   s.gt_joints.size(0), " frames, the rotations ", s.gt_rotations.size(0));
      ETHEAD_CHECK(s.pred_joints.size(0) == s.pred_rotations.size(0), "predicted joints have ",
                   s.pred_joints.size(0), " frames, the rotations ", s.pred_rotations.size(0));
      ETHEAD_CHECK(s.gt_joints.size(1) == s.pred_joints.size(1), "ground truth has ",
                   s.gt_joints.size(1), " joints, the prediction ", s.pred_joints.size(1));
      if (r.face) {
        ETHEAD_CHECK(t == r.frames, "head sequence length ", t, " differs from the face's ",
                     r.frames);
      }
      r.frames = t;
      const BeatOptions beat{config_.beat_smoothing_sigma, config_.beat_truncate};
      r.gt_beats = HeadMotionBeats(s.gt_rotations, beat, t);
      r.pred_beats = HeadMotionBeats(s.pred_rotations, beat, t);
      r.head_acc_gt = RotationAccelerationNorms(s.gt_rotations, t);
      r.head_acc_pred = RotationAccelerationNorms(s.pred_rotations, t);
      if (t >= kKineticMinFrames) {
        KineticOptions k;
        k.frame_time = config_.kinetic_frame_time;
        k.sliding_window = config_.kinetic_sliding_window;
        k.up_axis = config_.kinetic_up_axis;
        k.float32_output = config_.kinetic_float32;
        r.gt_features = KineticFeatures(s.gt_joints, k, t);
        r.pred_features = KineticFeatures(s.pred_joints, k, t);
      }
    }
    for (const Record& o : records_) ETHEAD_CHECK(o.name != r.name, "added twice");
    records_.push_back(std::move(r));
  });
}

namespace {
// Pooled means of the acceleration sums and their ratio, into *gt, *pred, *ratio.
void Smoothness(const AccelerationSum& g, const AccelerationSum& p, const char* what,
                std::optional<double>* gt, std::optional<double>* pred,
                std::optional<double>* ratio, std::vector<std::string>* notes) {
  if (g.terms == 0) return;  // no sequence of >= 3 frames with this data
  *gt = g.sum / static_cast<double>(g.terms);
  *pred = p.sum / static_cast<double>(p.terms);
  if (**gt > 0) {
    *ratio = **pred / **gt;
  } else {
    notes->push_back(
        StrCat("the ground truth's ", what, " does not move: no ", what, " acceleration ratio"));
  }
}
void AddTo(AccelerationSum* total, const AccelerationSum& a) {
  total->sum += a.sum;
  total->terms += a.terms;
}
}  // namespace

MetricSet Evaluator::Aggregate(const std::vector<const Record*>& records) const {
  MetricSet m;
  AccelerationSum face_gt, face_pred, head_gt, head_pred;
  m.sequences = static_cast<int64_t>(records.size());
  double lip = 0.0, upper = 0.0, fdd = 0.0, ba = 0.0;
  int64_t face_frames = 0;
  std::vector<const Record*> fid_records;
  for (const Record* r : records) {
    m.frames += r->frames;
    if (r->face) {
      ++m.face_sequences;
      face_frames += r->frames;
      lip += r->lip_sum;
      upper += r->upper_sum;
      const double diff = r->d_gt - r->d_pred;
      fdd += config_.fdd_signed ? diff : std::abs(diff);
      AddTo(&face_gt, r->face_acc_gt);
      AddTo(&face_pred, r->face_acc_pred);
    }
    if (r->head) {
      ++m.head_sequences;
      AddTo(&head_gt, r->head_acc_gt);
      AddTo(&head_pred, r->head_acc_pred);
      const auto score = config_.beat_average_over == "pred"
                             ? BeatAlignScore(r->pred_beats, r->gt_beats, config_.beat_score_sigma)
                             : BeatAlignScore(r->gt_beats, r->pred_beats, config_.beat_score_sigma);
      if (score) {
        ba += *score;
        ++m.ba_sequences;
      } else {
        m.ba_excluded.push_back(r->name);
      }
      if (r->gt_features.empty()) {
        m.fid_excluded.push_back(r->name);
      } else {
        fid_records.push_back(r);
      }
    }
  }
  if (m.face_sequences > 0) {
    m.lve = lip / static_cast<double>(face_frames);
    m.eve = upper / static_cast<double>(face_frames);
    m.fdd = fdd / static_cast<double>(m.face_sequences);
  } else {
    m.notes.push_back("no sequence with face data: LVE, EVE and FDD not computed");
  }
  if (m.ba_sequences > 0) {
    m.ba = ba / static_cast<double>(m.ba_sequences);
  } else if (m.head_sequences > 0) {
    m.notes.push_back(
        "no sequence with beats in both ground truth and prediction: BA not computed");
  }
  if (!m.ba_excluded.empty()) {
    m.notes.push_back(StrCat(m.ba_excluded.size(),
                             " sequence(s) without a beat in ground truth or prediction left out "
                             "of BA"));
  }
  m.fid_sequences = static_cast<int64_t>(fid_records.size());
  if (m.fid_sequences >= 2) {
    const Eigen::Index d = static_cast<Eigen::Index>(fid_records[0]->gt_features.size());
    Eigen::MatrixXd pred(m.fid_sequences, d), gt(m.fid_sequences, d);
    for (Eigen::Index i = 0; i < m.fid_sequences; ++i) {
      for (Eigen::Index k = 0; k < d; ++k) {
        gt(i, k) = fid_records[i]->gt_features[k];
        pred(i, k) = fid_records[i]->pred_features[k];
      }
    }
    const FidResult f = FidK(pred, gt, FidOptions{config_.fid_eps, config_.fid_std_eps});
    m.fid_k = f.fid;
    m.fid_eps_retry = f.eps_retry;
    m.fid_reliable = m.fid_sequences >= config_.fid_min_sequences;
    if (!m.fid_reliable)
      m.notes.push_back(StrCat("FID_k over ", m.fid_sequences, " sequences, fewer than ",
                               config_.fid_min_sequences,
                               " (fid_min_sequences): unreliable, marked †"));
  } else if (m.head_sequences > 0) {
    m.notes.push_back(StrCat("FID_k needs at least 2 sequences of >= ", kKineticMinFrames,
                             " frames, got ", m.fid_sequences));
  }
  if (!m.fid_excluded.empty()) {
    m.notes.push_back(StrCat(m.fid_excluded.size(), " sequence(s) shorter than ", kKineticMinFrames,
                             " frames left out of FID_k"));
  }
  Smoothness(face_gt, face_pred, "face", &m.face_acc_gt, &m.face_acc_pred, &m.face_acc_ratio,
             &m.notes);
  Smoothness(head_gt, head_pred, "head", &m.head_acc_gt, &m.head_acc_pred, &m.head_acc_ratio,
             &m.notes);
  return m;
}

MetricsReport Evaluator::Finish() const {
  ETHEAD_CHECK(!records_.empty(), "metrics: no sequence was added");
  MetricsReport report;
  report.config = config_;
  std::vector<const Record*> all;
  std::map<std::string, std::vector<const Record*>> by_emotion;
  for (const Record& r : records_) {
    all.push_back(&r);
    by_emotion[r.emotion.empty() ? "unknown" : r.emotion].push_back(&r);
  }
  report.all = Aggregate(all);
  if (config_.per_emotion) {
    for (const auto& [emotion, recs] : by_emotion) report.per_emotion[emotion] = Aggregate(recs);
  }
  return report;
}

namespace {

Json Optional(const std::optional<double>& v) { return v ? Json(*v) : Json(nullptr); }

Json SetToJson(const MetricSet& m) {
  Json j;
  j["sequences"] = m.sequences;
  j["frames"] = m.frames;
  j["face_sequences"] = m.face_sequences;
  j["head_sequences"] = m.head_sequences;
  j["lve"] = Optional(m.lve);
  j["eve"] = Optional(m.eve);
  j["fdd"] = Optional(m.fdd);
  j["ba"] = Optional(m.ba);
  j["fid_k"] = Optional(m.fid_k);
  j["ba_sequences"] = m.ba_sequences;
  j["ba_excluded"] = m.ba_excluded;
  j["fid_sequences"] = m.fid_sequences;
  j["fid_reliable"] = m.fid_reliable;
  j["fid_excluded"] = m.fid_excluded;
  j["fid_eps_retry"] = m.fid_eps_retry;
  j["face_acc_gt"] = Optional(m.face_acc_gt);
  j["face_acc_pred"] = Optional(m.face_acc_pred);
  j["face_acc_ratio"] = Optional(m.face_acc_ratio);
  j["head_acc_gt"] = Optional(m.head_acc_gt);
  j["head_acc_pred"] = Optional(m.head_acc_pred);
  j["head_acc_ratio"] = Optional(m.head_acc_ratio);
  j["notes"] = m.notes;
  return j;
}

std::string Cell(const std::optional<double>& v, double unit) {
  if (!v) return "-";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.4f", *v / unit);
  return buf;
}

std::string Row(const std::string& label, const MetricSet& m) {
  return StrCat("| ", label, " | ", m.sequences, " | ", m.frames, " | ",
                Cell(m.lve, DisplayUnit("lve")), " | ", Cell(m.eve, DisplayUnit("eve")), " | ",
                Cell(m.fdd, DisplayUnit("fdd")), " | ", Cell(m.ba, DisplayUnit("ba")), " | ",
                Cell(m.fid_k, DisplayUnit("fid_k")), m.fid_k && !m.fid_reliable ? " †" : "", " | ",
                Cell(m.face_acc_ratio, 1.0), " | ", Cell(m.head_acc_ratio, 1.0), " |\n");
}

}  // namespace

Json MetricsReport::ToJson() const {
  Json j;
  j["units"] = {{"lve", "m^2"}, {"eve", "m^2"}, {"fdd", "m^2"}, {"ba", "1"}, {"fid_k", "1"}};
  j["all"] = SetToJson(all);
  Json pe = Json::object();
  for (const auto& [emotion, m] : per_emotion) pe[emotion] = SetToJson(m);
  j["per_emotion"] = pe;
  j["config"] = ::ethead::ToJson(config);
  return j;
}

Json MetricsReport::SmoothnessJson() const {
  const auto v = [](const std::optional<double>& x) { return x.value_or(0.0); };
  return {{"face_acc_pred", v(all.face_acc_pred)}, {"face_acc_gt", v(all.face_acc_gt)},
          {"face_ratio", v(all.face_acc_ratio)},   {"head_acc_pred", v(all.head_acc_pred)},
          {"head_acc_gt", v(all.head_acc_gt)},     {"head_ratio", v(all.head_acc_ratio)}};
}

std::string MetricsReport::ToMarkdown() const {
  // "LVE (×1e-5) ↓": each metric's name, DisplayUnit and better direction.
  std::string s = "| set | sequences | frames |";
  const std::map<std::string, std::string> label = {
      {"lve", "LVE"}, {"eve", "EVE"}, {"fdd", "FDD"}, {"ba", "BA"}, {"fid_k", "FID_k"}};
  for (const auto& [name, unit] : DisplayUnits())
    s += StrCat(" ", label.at(name), " (×1e", std::lround(std::log10(unit)), ") ",
                name == "ba" ? "↑" : "↓", " |");
  s += " face acc. ratio | head acc. ratio |\n"
       "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
  s += Row("all", all);
  for (const auto& [emotion, m] : per_emotion) s += Row(emotion, m);
  s += "\nLVE, EVE, FDD in squared metres (vertices in metres, zero head pose), divided by the "
       "unit in the header.";
  s += config.fdd_signed ? " FDD: signed mean of D_gt - D_pred (CodeTalker).\n"
                         : " FDD: mean of |D_gt - D_pred|.";
  s += " Acc. ratio: the prediction's mean acceleration (second difference) of the face "
       "vertices / head rotation matrices over the ground truth's; 1 = as smooth as the data.\n";
  for (const auto& n : all.notes) s += "\n- " + n;
  if (!all.notes.empty()) s += "\n";
  bool flagged = all.fid_k && !all.fid_reliable;
  for (const auto& [emotion, m] : per_emotion) flagged = flagged || (m.fid_k && !m.fid_reliable);
  if (flagged)
    s += StrCat("\n† FID_k over fewer than ", config.fid_min_sequences,
                " sequences: a Fréchet distance of so few samples is dominated by sampling "
                "noise; compare only rows without †.\n");
  return s;
}

}  // namespace ethead::metrics
