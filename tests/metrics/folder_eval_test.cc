// Folder evaluation with a small synthetic linear "FLAME": pairing by name,
// file checks, and the metrics of the skinned sequences against the numpy /
// scipy references.
#include "ethead/metrics/folder_eval.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "ethead/core/error.h"
#include "ethead/io/npy.h"
#include "python_reference.h"

namespace ethead::metrics {
namespace {
namespace fs = std::filesystem;

constexpr int64_t kV = 40, kE = 50, kS = 100;  // exp and shape as in sequence files

at::Tensor Rotate(const at::Tensor& aa) {  // (T, 3) -> (T, 3, 3) by the matrix exponential
  const at::Tensor z = at::zeros_like(aa.select(1, 0));
  const at::Tensor x = aa.select(1, 0), y = aa.select(1, 1), w = aa.select(1, 2);
  return at::matrix_exp(at::stack({z, -w, y, w, z, -x, -y, x, z}, 1).view({-1, 3, 3}));
}

class LinearSkinner : public SequenceSkinner {
 public:
  LinearSkinner() {
    at::manual_seed(77);
    base_ = at::randn({kV, 3}, at::kDouble) * 0.1;
    shapedirs_ = at::randn({kS, kV, 3}, at::kDouble) * 0.01;
    expdirs_ = at::randn({kE, kV, 3}, at::kDouble) * 0.002;
    jawdirs_ = at::randn({3, kV, 3}, at::kDouble) * 0.01;
  }
  at::Tensor Template(const at::Tensor& shape) const override {
    return base_ + at::einsum("s,svk->vk", {shape.to(at::kDouble), shapedirs_});
  }
  at::Tensor FaceVertices(const at::Tensor& exp, const at::Tensor& jaw,
                          const at::Tensor& shape) const override {
    return Template(shape).unsqueeze(0) +
           at::einsum("te,evk->tvk", {exp.to(at::kDouble), expdirs_}) +
           at::einsum("tj,jvk->tvk", {jaw.to(at::kDouble), jawdirs_});
  }
  at::Tensor HeadJoints(const at::Tensor& exp, const at::Tensor& jaw, const at::Tensor& neck,
                        const at::Tensor& shape) const override {
    const at::Tensor v = FaceVertices(exp, jaw, shape);
    const at::Tensor joints = v.slice(1, 0, 3);  // three "joints" riding on the face
    return at::matmul(Rotate(neck.to(at::kDouble)), joints.transpose(1, 2)).transpose(1, 2);
  }

 private:
  at::Tensor base_, shapedirs_, expdirs_, jawdirs_;
};

io::TensorMap Sequence(int64_t t, uint64_t seed, const at::Tensor& shape) {
  at::manual_seed(seed);
  const at::Tensor tt = at::arange(t, at::kDouble).view({-1, 1});
  io::TensorMap m;
  m["exp"] =
      (at::sin(0.2 * tt + at::randn({1, kE}, at::kDouble)) + 0.1 * at::randn({t, kE}, at::kDouble))
          .to(at::kFloat);
  // float32 like the files flame::ReadFlameSequence returns, so that the
  // references see exactly the values the evaluation sees.
  m["jaw"] = (0.05 * at::sin(0.3 * tt + at::randn({1, 3}, at::kDouble))).to(at::kFloat);
  m["neck"] = (0.1 * at::sin((0.05 + 0.02 * static_cast<double>(seed % 4)) * tt +
                             at::randn({1, 3}, at::kDouble)))
                  .to(at::kFloat);
  m["shape"] = shape.to(at::kFloat);
  m["fps"] = at::tensor(25.0);
  return m;
}

class FolderEval : public ::testing::Test {
 protected:
  void SetUp() override {
    fs::create_directories(root_ / "gt");
    fs::create_directories(root_ / "pred");
  }
  std::string Gt() const { return (root_ / "gt").string(); }
  std::string Pred() const { return (root_ / "pred").string(); }
  void Write(const std::string& side, const std::string& name, const io::TensorMap& m) {
    io::WriteNpz((root_ / side / (name + ".npz")).string(), m);
  }
  ethead::testing::TempDir dir_;
  fs::path root_{dir_.path()};
};

Regions TestRegions() { return {at::arange(0, 12, at::kLong), at::arange(10, 30, at::kLong)}; }

TEST_F(FolderEval, MatchesReferencesOnSkinnedSequences) {
  const LinearSkinner skin;
  io::TensorMap vin, bin, fin;
  const int n = 12;
  for (int i = 0; i < n; ++i) {
    const at::Tensor shape = at::randn({kS}, at::kFloat);
    const int64_t t = 50 + 7 * i;
    const std::string name = "clip" + std::to_string(100 + i);
    const io::TensorMap g = Sequence(t, 10 + i, shape);
    io::TensorMap p = Sequence(t + i % 3, 50 + i, shape);
    if (i == 0) p["shape"] = at::zeros({kS}, at::kFloat);  // ignored, with a warning
    Write("gt", name, g);
    Write("pred", name, p);
    // The reference inputs: the same skinning, computed here, the prediction cut.
    const std::string k = std::to_string(i);
    vin["gt" + k] = skin.FaceVertices(g.at("exp"), g.at("jaw"), shape);
    vin["pred" + k] = skin.FaceVertices(p.at("exp"), p.at("jaw"), shape);
    vin["tmpl" + k] = skin.Template(shape);
    bin["gt" + k] = g.at("neck");
    bin["pred" + k] = p.at("neck");
    fin["gt" + k] = skin.HeadJoints(g.at("exp"), g.at("jaw"), g.at("neck"), shape);
    fin["pred" + k] = skin.HeadJoints(p.at("exp"), p.at("jaw"), p.at("neck"), shape);
  }
  const Regions r = TestRegions();
  for (auto* m : {&vin, &bin, &fin}) (*m)["count"] = at::tensor(static_cast<int64_t>(n));
  vin["lips"] = r.lips;
  vin["upper"] = r.upper;
  bin["sigma"] = at::tensor(5.0);
  bin["truncate"] = at::tensor(4.0);
  fin["frame_time"] = at::tensor(1.0 / 25.0);
  fin["window"] = at::tensor(static_cast<int64_t>(2));
  fin["up"] = at::tensor(static_cast<int64_t>(1));
  const auto vref = testing::RunReference("vertex", vin);
  const auto bref = testing::RunReference("ba", bin);
  const auto fref = testing::RunReference("fid_pipeline", fin);

  FolderEvalOptions o;
  o.emotion_of = [](const std::string& name) { return name < "clip106" ? "calm" : "sad"; };
  MetricsConfig c;
  c.per_emotion = true;
  const MetricsReport rep = EvaluateFolders(Gt(), Pred(), skin, r, c, o);
  auto rel = [](double got, double want, double tol) {
    EXPECT_NEAR(got, want, tol * std::abs(want)) << "want " << want;
  };
  rel(*rep.all.lve, vref.at("lve").item<double>(), 1e-6);
  rel(*rep.all.eve, vref.at("eve").item<double>(), 1e-6);
  rel(*rep.all.fdd, vref.at("fdd_abs").item<double>(), 1e-6);
  rel(*rep.all.ba, bref.at("ba").item<double>(), 1e-6);
  rel(*rep.all.fid_k, fref.at("fid").item<double>(), 1e-4);
  EXPECT_EQ(rep.all.sequences, n);
  EXPECT_EQ(rep.per_emotion.at("calm").sequences, 6);
  EXPECT_EQ(rep.per_emotion.at("sad").sequences, 6);
}

TEST_F(FolderEval, UnmatchedAndMismatchedFiles) {
  const LinearSkinner skin;
  const at::Tensor shape = at::zeros({kS}, at::kFloat);
  Write("gt", "a", Sequence(20, 1, shape));
  Write("gt", "b", Sequence(20, 2, shape));
  Write("pred", "a", Sequence(20, 3, shape));
  Write("pred", "c", Sequence(20, 4, shape));
  auto message = [&] {
    try {
      EvaluateFolders(Gt(), Pred(), skin, TestRegions(), {});
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string m = message();
  EXPECT_NE(m.find("no prediction for b"), std::string::npos) << m;
  EXPECT_NE(m.find("no ground truth for c"), std::string::npos) << m;

  fs::remove(root_ / "gt" / "b.npz");
  fs::remove(root_ / "pred" / "c.npz");
  io::TensorMap bad = Sequence(20, 3, shape);
  bad["exp"] = at::zeros({20, kE + 1});
  Write("pred", "a", bad);
  m = message();
  EXPECT_NE(m.find("member 'exp' has shape"), std::string::npos) << m;
  EXPECT_NE(m.find("a.npz"), std::string::npos) << m;

  bad = Sequence(20, 3, shape);
  bad.erase("neck");
  Write("pred", "a", bad);
  m = message();
  EXPECT_NE(m.find("neck"), std::string::npos) << m;

  bad = Sequence(20, 3, shape);
  bad["jaw"] = at::zeros({19, 3});
  Write("pred", "a", bad);
  m = message();
  EXPECT_NE(m.find("member 'jaw' has shape"), std::string::npos) << m;

  Write("pred", "a", Sequence(15, 3, shape));  // shorter than the ground truth
  m = message();
  EXPECT_NE(m.find("fewer than the ground truth"), std::string::npos) << m;

  bad = Sequence(20, 3, shape);
  bad["fps"] = at::tensor(30.0);
  Write("pred", "a", bad);
  m = message();
  EXPECT_NE(m.find("fps"), std::string::npos) << m;

  EXPECT_THROW(EvaluateFolders((root_ / "none").string(), Pred(), skin, TestRegions(), {}), Error);
}

}  // namespace
}  // namespace ethead::metrics
