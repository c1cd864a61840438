// LVE, EVE and FDD against a numpy transcription of CodeTalker's cal_metric.py.
#include "ethead/metrics/vertex_metrics.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "ethead/core/error.h"
#include "ethead/metrics/evaluator.h"
#include "python_reference.h"

namespace ethead::metrics {
namespace {

constexpr int64_t kVertices = 60;

struct FaceSet {
  std::vector<at::Tensor> gt, pred, tmpl;
};

Regions TestRegions() {
  Regions r;
  r.lips = at::arange(10, 25, at::kLong);
  // eye_region and forehead overlap in 30..34, as FLAME's do.
  r.upper = RegionUnion({at::arange(26, 35, at::kLong), at::arange(30, 48, at::kLong)});
  return r;
}

// Random sequences around a template, with predictions longer than the GT.
FaceSet RandomSet(int n, uint64_t seed, bool structured) {
  at::manual_seed(seed);
  FaceSet s;
  for (int i = 0; i < n; ++i) {
    const int64_t t = 7 + 5 * i;
    const at::Tensor tmpl = at::randn({kVertices, 3}, at::kDouble) * 0.1;
    at::Tensor gt, pred;
    if (structured) {
      // Sinusoidal "mouth opening" along y plus a slow drift: a smooth motion
      // where the prediction lags one frame behind.
      const at::Tensor tt = at::arange(t + 3, at::kDouble).view({-1, 1, 1});
      const at::Tensor phase = at::arange(kVertices, at::kDouble).view({1, -1, 1}) * 0.1;
      const at::Tensor dir = at::tensor({0.2, 1.0, 0.1}, at::kDouble).view({1, 1, 3});
      const at::Tensor motion = 0.004 * at::sin(0.3 * tt + phase) * dir + 1e-4 * tt;
      const at::Tensor seq = tmpl.unsqueeze(0) + motion;
      gt = seq.slice(0, 1, t + 1);
      pred = seq.slice(0, 0, t + 3);  // one frame behind, two frames longer
    } else {
      gt = tmpl.unsqueeze(0) + 0.003 * at::randn({t, kVertices, 3}, at::kDouble);
      pred = tmpl.unsqueeze(0) + 0.003 * at::randn({t + i % 3, kVertices, 3}, at::kDouble);
    }
    s.gt.push_back(gt);
    s.pred.push_back(pred.to(at::kFloat));  // dtype is converted inside
    s.tmpl.push_back(tmpl);
  }
  return s;
}

io::TensorMap ToInputs(const FaceSet& s, const Regions& r) {
  io::TensorMap m;
  m["count"] = at::tensor(static_cast<int64_t>(s.gt.size()));
  for (size_t i = 0; i < s.gt.size(); ++i) {
    m["gt" + std::to_string(i)] = s.gt[i];
    m["pred" + std::to_string(i)] = s.pred[i].to(at::kDouble);
    m["tmpl" + std::to_string(i)] = s.tmpl[i];
  }
  m["lips"] = r.lips;
  m["upper"] = r.upper;
  return m;
}

MetricsReport Evaluate(const FaceSet& s, const Regions& r, MetricsConfig config = {}) {
  Evaluator ev(config, r);
  for (size_t i = 0; i < s.gt.size(); ++i) {
    SequenceSample x;
    x.name = "seq" + std::to_string(i);
    x.gt_vertices = s.gt[i];
    x.pred_vertices = s.pred[i];
    x.templ = s.tmpl[i];
    ev.Add(x);
  }
  return ev.Finish();
}

double Scalar(const io::TensorMap& m, const std::string& k) { return m.at(k).item<double>(); }

void ExpectRel(double got, double want, double rel = 1e-6) {
  EXPECT_NEAR(got, want, rel * std::abs(want) + 1e-300) << "want " << want;
}

class FaceMetrics : public ::testing::TestWithParam<bool> {};

TEST_P(FaceMetrics, MatchesCodeTalkerReference) {
  const Regions r = TestRegions();
  const FaceSet s = RandomSet(5, 11, GetParam());
  const auto ref = testing::RunReference("vertex", ToInputs(s, r));
  for (bool is_signed : {false, true}) {
    MetricsConfig c;
    c.fdd_signed = is_signed;
    const MetricsReport rep = Evaluate(s, r, c);
    ExpectRel(*rep.all.lve, Scalar(ref, "lve"));
    ExpectRel(*rep.all.eve, Scalar(ref, "eve"));
    ExpectRel(*rep.all.fdd, Scalar(ref, is_signed ? "fdd_signed" : "fdd_abs"));
    int64_t frames = 0;
    for (const auto& g : s.gt) frames += g.size(0);
    EXPECT_EQ(rep.all.frames, frames);
    EXPECT_EQ(rep.all.sequences, 5);
  }
  // Per-frame maxima, frame by frame, for the first sequence.
  const auto lip = MaxSquaredErrorPerFrame(s.gt[0], s.pred[0], r.lips);
  const at::Tensor want = ref.at("lip_frames");
  ASSERT_EQ(static_cast<int64_t>(lip.size()), s.gt[0].size(0));
  for (size_t t = 0; t < lip.size(); ++t) {
    ExpectRel(lip[t], want[static_cast<int64_t>(t)].item<double>());
  }
}

INSTANTIATE_TEST_SUITE_P(RandomAndStructured, FaceMetrics, ::testing::Values(false, true));

TEST(FaceMetricsEdge, IdenticalPredictionGivesZero) {
  const Regions r = TestRegions();
  FaceSet s = RandomSet(3, 5, false);
  for (size_t i = 0; i < s.gt.size(); ++i) s.pred[i] = s.gt[i].clone();
  const MetricsReport rep = Evaluate(s, r);
  EXPECT_EQ(*rep.all.lve, 0.0);
  EXPECT_EQ(*rep.all.eve, 0.0);
  EXPECT_EQ(*rep.all.fdd, 0.0);
}

TEST(FaceMetricsEdge, SingleFrame) {
  const Regions r = TestRegions();
  FaceSet s = RandomSet(1, 6, false);
  s.gt[0] = s.gt[0].slice(0, 0, 1);
  s.pred[0] = s.pred[0].slice(0, 0, 1);
  const auto ref = testing::RunReference("vertex", ToInputs(s, r));
  const MetricsReport rep = Evaluate(s, r);
  ExpectRel(*rep.all.lve, Scalar(ref, "lve"));
  ExpectRel(*rep.all.eve, Scalar(ref, "eve"));
  EXPECT_EQ(*rep.all.fdd, 0.0);  // a std over one frame is 0 on both sides
  EXPECT_EQ(rep.all.frames, 1);
}

TEST(FaceMetricsEdge, ShorterPredictionIsAnErrorUnlessAsked) {
  const Regions r = TestRegions();
  FaceSet s = RandomSet(1, 7, false);
  s.pred[0] = s.pred[0].slice(0, 0, s.gt[0].size(0) - 2);
  try {
    Evaluate(s, r);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("seq0"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fewer than the ground truth"), std::string::npos);
  }
  MetricsConfig c;
  c.length_policy = "cut_to_shorter";
  const MetricsReport rep = Evaluate(s, r, c);
  EXPECT_EQ(rep.all.frames, s.gt[0].size(0) - 2);
  // The same as cutting the ground truth by hand.
  FaceSet cut = s;
  cut.gt[0] = s.gt[0].slice(0, 0, s.gt[0].size(0) - 2);
  const auto ref = testing::RunReference("vertex", ToInputs(cut, r));
  ExpectRel(*rep.all.lve, Scalar(ref, "lve"));
  ExpectRel(*rep.all.fdd, Scalar(ref, "fdd_abs"));
}

TEST(FaceMetricsEdge, RegionUnionRemovesDuplicates) {
  const at::Tensor u =
      RegionUnion({at::tensor({5, 1, 3}, at::kInt), at::tensor({3, 9, 1}, at::kLong)});
  ASSERT_EQ(u.numel(), 4);
  EXPECT_EQ(u[0].item<int64_t>(), 1);
  EXPECT_EQ(u[3].item<int64_t>(), 9);
  EXPECT_THROW(RegionUnion({at::tensor({-1}, at::kLong)}), Error);
  EXPECT_THROW(RegionUnion({at::tensor({1.5})}), Error);
}

TEST(FaceMetricsEdge, BadShapesNameTheProblem) {
  const Regions r = TestRegions();
  const at::Tensor gt = at::zeros({4, kVertices, 3}, at::kDouble);
  EXPECT_THROW(MaxSquaredErrorPerFrame(gt, at::zeros({4, kVertices - 1, 3}), r.lips), Error);
  EXPECT_THROW(MaxSquaredErrorPerFrame(gt, at::zeros({4, kVertices, 2}), r.lips), Error);
  EXPECT_THROW(MaxSquaredErrorPerFrame(gt, gt, at::tensor({kVertices}, at::kLong)), Error);
  EXPECT_THROW(UpperFaceDynamics(gt, at::zeros({kVertices, 2}), r.upper), Error);
  try {
    MaxSquaredErrorPerFrame(gt, at::zeros({4, kVertices, 2}), r.lips);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("(4, 60, 2)"), std::string::npos) << e.what();
  }
}

TEST(FaceMetricsEdge, RegionsFromNpz) {
  io::TensorMap m;
  m["lips"] = at::tensor({1, 2}, at::kLong);
  m["eye_region"] = at::tensor({4, 5, 6}, at::kLong);
  m["forehead"] = at::tensor({6, 7}, at::kLong);
  const Regions r = Regions::FromNpz(m, "regions.npz");
  EXPECT_EQ(r.upper.numel(), 4);
  m.erase("forehead");
  try {
    Regions::FromNpz(m, "regions.npz");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("forehead"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("regions.npz"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ethead::metrics
