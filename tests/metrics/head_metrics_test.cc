// BA, kinetic features, sqrtm and FID_k against numpy/scipy references written
// from Bailando's beat_align_score.py / metrics_new.py and AIST++'s kinetic.py.
#include "ethead/metrics/head_metrics.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/metrics/evaluator.h"
#include "ethead/metrics/kinetic.h"
#include "python_reference.h"

namespace ethead::metrics {
namespace {

void ExpectRel(double got, double want, double rel = 1e-6) {
  EXPECT_NEAR(got, want, rel * std::abs(want) + 1e-300) << "want " << want;
}

at::Tensor ToTensor(const std::vector<double>& v) {
  return at::tensor(at::ArrayRef<double>(v), at::kDouble);
}

std::vector<int64_t> ToIndices(const at::Tensor& t) {
  const at::Tensor c = t.to(at::kLong).contiguous();
  return std::vector<int64_t>(c.data_ptr<int64_t>(), c.data_ptr<int64_t>() + c.numel());
}

// Head rotations: a random walk of axis-angles, or a structured nod
// (sinusoidal pitch with a slow yaw) whose speed has clear periodic minima.
at::Tensor HeadRotations(int64_t t, uint64_t seed, bool structured) {
  at::manual_seed(seed);
  if (structured) {
    const at::Tensor tt = at::arange(t, at::kDouble);
    const double f = 0.05 + 0.01 * static_cast<double>(seed % 5);
    return at::stack(
        {0.2 * at::sin(f * tt), 0.05 * at::sin(0.013 * tt + 1.0), 0.02 * at::cos(0.031 * tt)}, 1);
  }
  return at::cumsum(0.03 * at::randn({t, 3}, at::kDouble), 0) + 0.1;
}

TEST(GaussianFilter, MatchesScipyForAllLengths) {
  at::manual_seed(3);
  for (int64_t n : {1, 2, 3, 5, 19, 20, 21, 41, 42, 100}) {
    for (double sigma : {5.0, 1.5}) {
      const at::Tensor x = at::randn({n}, at::kDouble);
      const std::vector<double> xv(x.data_ptr<double>(), x.data_ptr<double>() + n);
      const auto y = GaussianFilter1d(xv, sigma, 4.0);
      const auto ref = testing::RunReference(
          "gaussian", {{"x", x}, {"sigma", at::tensor(sigma)}, {"truncate", at::tensor(4.0)}});
      // float64 both: rtol about one float64 rounding unit.
      EXPECT_ALLCLOSE(ToTensor(y), ref.at("y"), 1e-12, 1e-15) << "n=" << n << " sigma=" << sigma;
    }
  }
}

TEST(StrictLocalMinima, LikeArgrelextremaLess) {
  // Plateaus and end points are never minima; strict dips are.
  const std::vector<double> x = {0, 1, 0.5, 0.5, 1, 0.2, 2, 2, 1, 3, -1};
  EXPECT_EQ(StrictLocalMinima(x), (std::vector<int64_t>{5, 8}));
  EXPECT_TRUE(StrictLocalMinima({1.0, 0.0}).empty());
  EXPECT_TRUE(StrictLocalMinima({}).empty());
}

class BeatAlignment : public ::testing::TestWithParam<bool> {};

TEST_P(BeatAlignment, MatchesBailandoReference) {
  const bool structured = GetParam();
  io::TensorMap in;
  std::vector<at::Tensor> gt, pred;
  const int n = 6;
  for (int i = 0; i < n; ++i) {
    const int64_t t = 60 + 37 * i;
    gt.push_back(HeadRotations(t, 100 + i, structured));
    pred.push_back(HeadRotations(t + (i % 2) * 4, 200 + i, structured));
    in["gt" + std::to_string(i)] = gt.back();
    in["pred" + std::to_string(i)] = pred.back();
  }
  in["count"] = at::tensor(static_cast<int64_t>(n));
  in["sigma"] = at::tensor(5.0);
  in["truncate"] = at::tensor(4.0);
  const auto ref = testing::RunReference("ba", in);
  for (int i = 0; i < n; ++i) {
    const std::string k = std::to_string(i);
    const auto speed = GeodesicSpeed(gt[i]);
    const at::Tensor want_speed = ref.at("speed" + k);
    ASSERT_EQ(static_cast<int64_t>(speed.size()), want_speed.numel());
    for (size_t t = 0; t < speed.size(); ++t) {
      ExpectRel(speed[t], want_speed[static_cast<int64_t>(t)].item<double>(), 1e-9);
    }
    const auto gb = HeadMotionBeats(gt[i], {});
    const auto pb = HeadMotionBeats(pred[i], {}, gt[i].size(0));
    EXPECT_EQ(gb, ToIndices(ref.at("gt_beats" + k))) << "sequence " << i;
    EXPECT_EQ(pb, ToIndices(ref.at("pred_beats" + k))) << "sequence " << i;
    EXPECT_FALSE(gb.empty());
    const auto score = BeatAlignScore(pb, gb, 3.0);
    ASSERT_TRUE(score.has_value());
    ExpectRel(*score, ref.at("scores")[i].item<double>());
  }
  // Through the evaluator (rotation matrices for the prediction this time).
  Regions r{at::tensor({0}, at::kLong), at::tensor({0}, at::kLong)};
  Evaluator ev({}, r);
  for (int i = 0; i < n; ++i) {
    SequenceSample s;
    s.name = "h" + std::to_string(i);
    s.gt_rotations = gt[i];
    s.pred_rotations = at::matrix_exp(
        at::stack(
            {at::zeros_like(pred[i].select(1, 0)), -pred[i].select(1, 2), pred[i].select(1, 1),
             pred[i].select(1, 2), at::zeros_like(pred[i].select(1, 0)), -pred[i].select(1, 0),
             -pred[i].select(1, 1), pred[i].select(1, 0), at::zeros_like(pred[i].select(1, 0))},
            1)
            .view({-1, 3, 3}));
    s.gt_joints = at::zeros({gt[i].size(0), 3, 3}, at::kDouble);
    s.pred_joints = at::zeros({pred[i].size(0), 3, 3}, at::kDouble);
    ev.Add(s);
  }
  const MetricsReport rep = ev.Finish();
  ExpectRel(*rep.all.ba, ref.at("ba").item<double>());
  EXPECT_EQ(rep.all.ba_sequences, n);
}

INSTANTIATE_TEST_SUITE_P(RandomAndStructured, BeatAlignment, ::testing::Values(false, true));

TEST(BeatAlignmentEdge, IdenticalMotionScoresOne) {
  const at::Tensor rot = HeadRotations(200, 9, true);
  const auto b = HeadMotionBeats(rot, {});
  ASSERT_FALSE(b.empty());
  EXPECT_DOUBLE_EQ(*BeatAlignScore(b, b), 1.0);
}

TEST(BeatAlignmentEdge, SequencesWithoutBeatsAreReportedAndLeftOut) {
  // Zero motion (constant speed 0) and a single frame have no strict minimum.
  const at::Tensor still = at::zeros({50, 3}, at::kDouble) + 0.1;
  EXPECT_TRUE(HeadMotionBeats(still, {}).empty());
  EXPECT_TRUE(HeadMotionBeats(still.slice(0, 0, 1), {}).empty());
  EXPECT_TRUE(GeodesicSpeed(still.slice(0, 0, 1)).empty());
  EXPECT_FALSE(BeatAlignScore({}, {3}).has_value());
  EXPECT_FALSE(BeatAlignScore({3}, {}).has_value());

  Regions r{at::tensor({0}, at::kLong), at::tensor({0}, at::kLong)};
  Evaluator ev({}, r);
  const at::Tensor moving = HeadRotations(120, 4, true);
  const at::Tensor joints = at::randn({120, 3, 3}, at::kDouble);
  ev.Add({"still",
          "",
          {},
          {},
          {},
          still,
          moving.slice(0, 0, 50),
          joints.slice(0, 0, 50),
          joints.slice(0, 0, 50)});
  ev.Add({"single",
          "",
          {},
          {},
          {},
          moving.slice(0, 0, 1),
          moving.slice(0, 0, 1),
          joints.slice(0, 0, 1),
          joints.slice(0, 0, 1)});
  ev.Add({"moving", "", {}, {}, {}, moving, moving, joints, joints});
  const MetricsReport rep = ev.Finish();
  EXPECT_EQ(rep.all.ba_excluded, (std::vector<std::string>{"still", "single"}));
  EXPECT_EQ(rep.all.ba_sequences, 1);
  EXPECT_DOUBLE_EQ(*rep.all.ba, 1.0);
  EXPECT_EQ(rep.all.fid_excluded, (std::vector<std::string>{"single"}));

  Evaluator none({}, r);
  none.Add({"still", "", {}, {}, {}, still, still, joints.slice(0, 0, 50), joints.slice(0, 0, 50)});
  const MetricsReport rn = none.Finish();
  EXPECT_FALSE(rn.all.ba.has_value());
  EXPECT_FALSE(rn.all.fid_k.has_value());  // one sequence: no covariance
  EXPECT_FALSE(rn.all.notes.empty());
}

TEST(BeatAlignmentEdge, BadRotationShape) {
  EXPECT_THROW(GeodesicSpeed(at::zeros({5, 4})), Error);
  EXPECT_THROW(GeodesicSpeed(at::zeros({5, 3, 2})), Error);
}

at::Tensor Trajectory(int64_t t, uint64_t seed, bool structured) {
  at::manual_seed(seed);
  const at::Tensor base =
      at::tensor({0.0, -0.02, 0.01, 0.03, 0.03, 0.09, -0.03, 0.03, 0.09}, at::kDouble)
          .view({1, 3, 3});
  if (structured) {
    const at::Tensor tt = at::arange(t, at::kDouble).view({-1, 1, 1});
    const double f = 0.07 + 0.01 * static_cast<double>(seed % 7);
    return base + 0.01 * at::sin(f * tt + at::arange(9, at::kDouble).view({1, 3, 3}));
  }
  return base + at::cumsum(0.002 * at::randn({t, 3, 3}, at::kDouble), 0);
}

TEST(KineticFeatures, MatchAistReference) {
  for (bool structured : {false, true}) {
    for (int64_t up : {1, 2}) {
      io::TensorMap in;
      std::vector<at::Tensor> p;
      for (int64_t t : {3, 4, 5, 30, 77}) {
        p.push_back(Trajectory(t, 40 + t, structured));
        in["p" + std::to_string(p.size() - 1)] = p.back();
      }
      in["count"] = at::tensor(static_cast<int64_t>(p.size()));
      in["frame_time"] = at::tensor(1.0 / 25.0);
      in["window"] = at::tensor(static_cast<int64_t>(2));
      in["up"] = at::tensor(up);
      const auto ref = testing::RunReference("kinetic", in);
      KineticOptions o;
      o.up_axis = up == 1 ? "y" : "z";
      for (size_t i = 0; i < p.size(); ++i) {
        const auto f = KineticFeatures(p[i], o);
        const at::Tensor want = ref.at("f" + std::to_string(i));
        ASSERT_EQ(static_cast<int64_t>(f.size()), want.numel());
        ASSERT_EQ(f.size(), 9u);
        for (size_t k = 0; k < f.size(); ++k) {
          ExpectRel(f[k], want[static_cast<int64_t>(k)].item<double>());
        }
      }
    }
  }
}

TEST(KineticFeatures, TooShortAndBadOptions) {
  EXPECT_THROW(KineticFeatures(at::zeros({2, 3, 3}), {}), Error);
  KineticOptions o;
  o.up_axis = "x";
  EXPECT_THROW(KineticFeatures(at::zeros({5, 3, 3}), o), Error);
  EXPECT_THROW(KineticFeatures(at::zeros({5, 3}), {}), Error);
}

Eigen::MatrixXd RandomPsd(int d, int rank, uint64_t seed) {
  at::manual_seed(seed);
  const at::Tensor a = at::randn({d, rank}, at::kDouble);
  const at::Tensor s = at::matmul(a, a.t()).contiguous();
  return Eigen::Map<const Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(s.data_ptr<double>(), d,
                                                                          d);
}

at::Tensor ToTensor(const Eigen::MatrixXd& m) {
  Eigen::Matrix<double, -1, -1, Eigen::RowMajor> r = m;
  return at::from_blob(r.data(), {m.rows(), m.cols()}, at::kDouble).clone();
}

TEST(Sqrtm, MatchesScipyOnPsdProducts) {
  struct Case {
    int d, rank1, rank2;
  };
  for (const Case c :
       {Case{9, 20, 20}, Case{9, 9, 9}, Case{4, 12, 12}, Case{9, 4, 20}, Case{9, 20, 5}}) {
    const Eigen::MatrixXd s1 = RandomPsd(c.d, c.rank1, 7 + c.rank1);
    const Eigen::MatrixXd s2 = RandomPsd(c.d, c.rank2, 70 + c.rank2);
    const auto ref = testing::RunReference("sqrtm", {{"s1", ToTensor(s1)}, {"s2", ToTensor(s2)}});
    const Eigen::MatrixXd x = SqrtmPsdProduct(s1, s2);
    const at::Tensor want = ref.at("root");
    const double scale = x.cwiseAbs().maxCoeff();
    for (int i = 0; i < c.d; ++i) {
      for (int j = 0; j < c.d; ++j) {
        EXPECT_NEAR(x(i, j), want[i][j].item<double>(), 1e-4 * scale)
            << "d=" << c.d << " ranks " << c.rank1 << "," << c.rank2;
      }
    }
    ExpectRel(TraceSqrtmPsdProduct(s1, s2), ref.at("trace").item<double>(), 1e-6);
    // And it is a square root.
    EXPECT_LT(((x * x) - s1 * s2).cwiseAbs().maxCoeff(), 1e-8 * (s1 * s2).cwiseAbs().maxCoeff());
  }
}

Eigen::MatrixXd Features(int n, int d, uint64_t seed, double shift) {
  at::manual_seed(seed);
  const at::Tensor f =
      (at::randn({n, d}, at::kDouble) * at::linspace(0.5, 3.0, d, at::kDouble) + shift)
          .contiguous();
  return Eigen::Map<const Eigen::Matrix<double, -1, -1, Eigen::RowMajor>>(f.data_ptr<double>(), n,
                                                                          d);
}

TEST(Fid, MatchesBailandoReference) {
  struct Case {
    int n_gt, n_pred;
    double shift;
  };
  for (const Case c : {Case{40, 30, 0.3}, Case{12, 15, 1.0}, Case{6, 5, 0.2}}) {
    const Eigen::MatrixXd gt = Features(c.n_gt, 9, 1 + c.n_gt, 0.0);
    const Eigen::MatrixXd pred = Features(c.n_pred, 9, 2 + c.n_pred, c.shift);
    const auto ref = testing::RunReference("fid", {{"gt", ToTensor(gt)}, {"pred", ToTensor(pred)}});
    const FidResult f = FidK(pred, gt);
    ExpectRel(f.fid, ref.at("fid").item<double>(), 1e-4);
    EXPECT_FALSE(f.eps_retry);
  }
}

TEST(Fid, IdenticalSetsGiveZero) {
  const Eigen::MatrixXd gt = Features(30, 9, 5, 0.0);
  EXPECT_NEAR(FidK(gt, gt).fid, 0.0, 1e-9);
  // 4 sequences: covariances of rank 3 in 9 dimensions. The square root
  // amplifies round-off in the 6 null directions (sqrt(1e-15) ~ 3e-8 each), so
  // "zero" is zero relative to tr Σ1 + tr Σ2 = 18 here.
  const Eigen::MatrixXd few = Features(4, 9, 6, 0.0);
  EXPECT_NEAR(FidK(few, few).fid, 0.0, 1e-6);
  EXPECT_THROW(FidK(gt.topRows(1), gt), Error);
  EXPECT_THROW(FidK(gt.leftCols(3), gt), Error);
}

TEST(Fid, EvaluatorFromJointTrajectories) {
  // Predictions longer than the GT are cut; features, normalisation and FID
  // as in the reference pipeline.
  io::TensorMap in;
  Regions r{at::tensor({0}, at::kLong), at::tensor({0}, at::kLong)};
  Evaluator ev({}, r);
  const int n = 14;
  for (int i = 0; i < n; ++i) {
    const int64_t t = 40 + 3 * i;
    const at::Tensor g = Trajectory(t, 300 + i, i % 2 == 0);
    const at::Tensor p = Trajectory(t + i % 3, 400 + i, i % 3 == 0);
    in["gt" + std::to_string(i)] = g;
    in["pred" + std::to_string(i)] = p;
    const at::Tensor rot = HeadRotations(t, 500 + i, true);
    ev.Add({"s" + std::to_string(i),
            "",
            {},
            {},
            {},
            rot,
            HeadRotations(t + i % 3, 600 + i, true),
            g,
            p});
  }
  in["count"] = at::tensor(static_cast<int64_t>(n));
  in["frame_time"] = at::tensor(1.0 / 25.0);
  in["window"] = at::tensor(static_cast<int64_t>(2));
  in["up"] = at::tensor(static_cast<int64_t>(1));
  const auto ref = testing::RunReference("fid_pipeline", in);
  const MetricsReport rep = ev.Finish();
  ASSERT_TRUE(rep.all.fid_k.has_value());
  ExpectRel(*rep.all.fid_k, ref.at("fid").item<double>(), 1e-4);
  EXPECT_EQ(rep.all.fid_sequences, n);
}

TEST(Smoothness, EvaluatorRatiosMatchNumpyReference) {
  // Ground truth: smooth vertex paths and head nods; predictions: the same
  // plus frame-wise jitter, some longer than the ground truth (cut).
  io::TensorMap in;
  Regions r{at::tensor({0}, at::kLong), at::tensor({1}, at::kLong)};
  Evaluator ev({}, r);
  const int n = 5;
  for (int i = 0; i < n; ++i) {
    const int64_t t = 20 + 7 * i;
    at::manual_seed(700 + i);
    const at::Tensor tt = at::arange(t, at::kDouble).reshape({t, 1, 1});
    const at::Tensor gt_v = 0.01 * at::sin(0.2 * tt + at::rand({1, 6, 3}, at::kDouble) * 6);
    const at::Tensor pred_v = at::cat(
        {gt_v + 3e-4 * at::randn({t, 6, 3}, at::kDouble), at::randn({i % 2, 6, 3}, at::kDouble)});
    const at::Tensor gt_r = HeadRotations(t, 800 + i, true);
    const at::Tensor pred_r =
        at::cat({gt_r + 2e-3 * at::randn({t, 3}, at::kDouble), at::zeros({i % 2, 3}, at::kDouble)});
    const std::string k = std::to_string(i);
    in["vert_gt" + k] = gt_v;
    in["vert_pred" + k] = pred_v;
    in["rot_gt" + k] = gt_r;
    in["rot_pred" + k] = pred_r;
    ev.Add({"s" + k, "", gt_v, pred_v, at::zeros({6, 3}, at::kDouble), gt_r, pred_r,
            Trajectory(t, 900 + i, true), Trajectory(pred_r.size(0), 950 + i, true)});
  }
  in["count"] = at::tensor(static_cast<int64_t>(n));
  const auto ref = testing::RunReference("smoothness", in);
  const MetricSet m = ev.Finish().all;
  ASSERT_TRUE(m.face_acc_ratio && m.head_acc_ratio);
  ExpectRel(*m.face_acc_gt, ref.at("vert_gt").item<double>(), 1e-10);
  ExpectRel(*m.face_acc_pred, ref.at("vert_pred").item<double>(), 1e-10);
  ExpectRel(*m.face_acc_ratio, ref.at("vert_ratio").item<double>(), 1e-10);
  ExpectRel(*m.head_acc_gt, ref.at("rot_gt").item<double>(), 1e-10);
  ExpectRel(*m.head_acc_ratio, ref.at("rot_ratio").item<double>(), 1e-10);
  EXPECT_GT(*m.face_acc_ratio, 1.5);  // the jitter is there to be measured
  const Json j = ev.Finish().ToJson();
  ExpectRel(j["all"]["head_acc_ratio"].get<double>(), ref.at("rot_ratio").item<double>(), 1e-10);
  EXPECT_NE(ev.Finish().ToMarkdown().find("face acc. ratio"), std::string::npos);
}

TEST(Smoothness, StillGroundTruthAndShortSequencesGiveNoRatio) {
  Regions r{at::tensor({0}, at::kLong), at::tensor({1}, at::kLong)};
  Evaluator still({}, r);
  const at::Tensor v = at::zeros({10, 2, 3}, at::kDouble);
  still.Add({"still",
             "",
             v,
             v + at::randn({10, 2, 3}, at::kDouble),
             at::zeros({2, 3}, at::kDouble),
             {},
             {},
             {},
             {}});
  const MetricSet m = still.Finish().all;
  EXPECT_EQ(*m.face_acc_gt, 0.0);
  EXPECT_FALSE(m.face_acc_ratio.has_value());
  EXPECT_FALSE(m.head_acc_gt.has_value());  // no head data
  bool noted = false;
  for (const auto& note : m.notes) noted = noted || note.find("does not move") != std::string::npos;
  EXPECT_TRUE(noted);
  Evaluator shorter({}, r);
  const at::Tensor two = at::randn({2, 2, 3}, at::kDouble);
  shorter.Add({"two", "", two, two, at::zeros({2, 3}, at::kDouble), {}, {}, {}, {}});
  EXPECT_FALSE(shorter.Finish().all.face_acc_gt.has_value());
  EXPECT_EQ(AccelerationNorms(two).terms, 0);
  EXPECT_THROW(AccelerationNorms(at::zeros({5, 2})), Error);
}

}  // namespace
}  // namespace ethead::metrics
