// FLAME loading and skinning. The skinning is compared with an independent
// numpy implementation of the smplx formulation (flame_lbs_reference.py) on
// the synthetic model with random shape, expression and all five joints.
#include "ethead/flame/flame_model.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <string>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/flame/regions.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/npy.h"

namespace ethead::flame {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const SyntheticFlame& Synth() {
  static const SyntheticFlame s = MakeSyntheticFlame(7);
  return s;
}

std::string ErrorOf(const io::TensorMap& arrays) {
  try {
    FlameModel::FromArrays(arrays, "bad.npz");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(FlameModel, SyntheticHasTheOfficialShapes) {
  const auto& m = Synth().model;
  EXPECT_EQ(m.at("v_template").sizes(), (at::IntArrayRef{5023, 3}));
  EXPECT_EQ(m.at("shapedirs").sizes(), (at::IntArrayRef{5023, 3, 400}));
  EXPECT_EQ(m.at("posedirs").sizes(), (at::IntArrayRef{5023, 3, 36}));
  EXPECT_EQ(m.at("J_regressor").sizes(), (at::IntArrayRef{5, 5023}));
  EXPECT_EQ(m.at("weights").sizes(), (at::IntArrayRef{5023, 5}));
  EXPECT_EQ(m.at("kintree_table").sizes(), (at::IntArrayRef{2, 5}));
  EXPECT_EQ(m.at("f").sizes(), (at::IntArrayRef{9976, 3}));
  EXPECT_TRUE(at::allclose(m.at("weights").sum(1), at::ones({5023}, at::kDouble)));
  // Deterministic for a seed, different across seeds in the random parts.
  const SyntheticFlame again = MakeSyntheticFlame(7), other = MakeSyntheticFlame(8);
  EXPECT_TRUE(at::equal(again.model.at("shapedirs"), m.at("shapedirs")));
  EXPECT_FALSE(at::equal(other.model.at("shapedirs"), m.at("shapedirs")));
  EXPECT_TRUE(at::equal(other.model.at("v_template"), m.at("v_template")));
}

TEST(FlameModel, SyntheticSurfaceIsManifoldAndOpenOnlyAtTheNeck) {
  at::Tensor f = Synth().model.at("f");
  // Directed edges: each appears once, and all but the neck rim have a twin.
  at::Tensor e = at::cat({f.index_select(1, at::tensor({0, 1}, at::kLong)),
                          f.index_select(1, at::tensor({1, 2}, at::kLong)),
                          f.index_select(1, at::tensor({2, 0}, at::kLong))});
  at::Tensor key = e.select(1, 0) * 5023 + e.select(1, 1);
  at::Tensor rkey = e.select(1, 1) * 5023 + e.select(1, 0);
  EXPECT_EQ(std::get<0>(at::_unique(key)).numel(), key.numel());
  at::Tensor has_twin = at::isin(key, rkey);
  const int64_t boundary = key.numel() - has_twin.sum().item<int64_t>();
  EXPECT_EQ(boundary, 60);  // the neck rim only
  at::Tensor rim = at::masked_select(e.select(1, 0), has_twin.logical_not());
  FlameRegions regions(Synth().regions, "synthetic");
  at::Tensor rim_region = regions.Get("boundary");
  EXPECT_TRUE(at::isin(rim, rim_region).all().item<bool>());
  EXPECT_EQ(std::get<0>(at::_unique(f)).numel(), 5023);  // every vertex is used
}

TEST(FlameModel, SkinningMatchesNumpyReference) {
  TempDir tmp;
  io::WriteNpz(tmp.Path("model.npz"), Synth().model);
  const FlameModel model = FlameModel::Load(tmp.Path("model.npz")).To(at::kCPU, at::kDouble);

  at::manual_seed(11);
  const int64_t B = 2, T = 3;
  auto opts = at::TensorOptions().dtype(at::kDouble);
  FlameParams p;
  p.shape = at::randn({B, 100}, opts) * 1.5;
  p.expression = at::randn({B, T, 50}, opts) * 1.5;
  p.global_pose = at::randn({B, T, 3}, opts) * 0.3;
  p.neck_pose = at::randn({B, T, 3}, opts) * 0.3;
  p.jaw_pose = at::randn({B, T, 3}, opts) * 0.2 + at::tensor({0.2, 0.0, 0.0}, opts);
  p.left_eye_pose = at::randn({B, T, 3}, opts) * 0.3;
  p.right_eye_pose = at::randn({B, T, 3}, opts) * 0.3;
  const FlameOutput out = model.Forward(p);
  ASSERT_EQ(out.vertices.sizes(), (at::IntArrayRef{B, T, 5023, 3}));
  ASSERT_EQ(out.joints.sizes(), (at::IntArrayRef{B, T, 5, 3}));

  io::TensorMap params;
  params["shape"] = p.shape.unsqueeze(1).expand({B, T, 100}).reshape({B * T, 100});
  params["expression"] = p.expression.reshape({B * T, 50});
  params["pose"] =
      at::stack({p.global_pose, p.neck_pose, p.jaw_pose, p.left_eye_pose, p.right_eye_pose}, 2)
          .reshape({B * T, 5, 3});
  io::WriteNpz(tmp.Path("params.npz"), params);
  ASSERT_TRUE(Succeeded(
      RunPython("flame/flame_lbs_reference.py",
                tmp.Path("model.npz") + " " + tmp.Path("params.npz") + " " + tmp.Path("ref.npz"))));
  const io::TensorMap ref = io::ReadNpz(tmp.Path("ref.npz"));
  at::Tensor ref_v = ref.at("vertices").reshape({B, T, 5023, 3});
  at::Tensor ref_j = ref.at("joints").reshape({B, T, 5, 3});
  // Bounds in metres; rtol about one rounding unit of the dtype compared.
  const double err64 = (out.vertices - ref_v).abs().max().item<double>();
  EXPECT_ALLCLOSE(out.vertices, ref_v, 1e-6, 1e-15) << "float64 vertices";
  EXPECT_ALLCLOSE(out.joints, ref_j, 1e-6, 1e-15) << "float64 joints";
  // The poses were large enough to matter.
  EXPECT_GT((ref_v - model.v_template()).abs().max().item<double>(), 0.02);

  // float32, as training and inference run it.
  const FlameModel model32 = model.To(at::kCPU, at::kFloat);
  FlameParams p32 = p;
  const at::Tensor v32 = model32.Forward(p32).vertices;
  const double err32 = (v32.to(at::kDouble) - ref_v).abs().max().item<double>();
  EXPECT_ALLCLOSE(v32, ref_v, 1e-5, 1e-7) << "float32 vertices";
  std::printf("LBS vs numpy reference: max vertex error %.3g m (float64), %.3g m (float32)\n",
              err64, err32);
}

TEST(FlameModel, PosedirsLayoutsAgree) {
  io::TensorMap a = Synth().model;
  const FlameModel m1 = FlameModel::FromArrays(a, "a");
  a["posedirs"] = Synth().model.at("posedirs").reshape({5023 * 3, 36});  // as in the pkl
  const FlameModel m2 = FlameModel::FromArrays(a, "b");
  a["posedirs"] = Synth().model.at("posedirs").reshape({-1, 36}).t().contiguous();  // smplx buffer
  const FlameModel m3 = FlameModel::FromArrays(a, "c");
  FlameParams p;
  p.jaw_pose = at::full({1, 1, 3}, 0.3);
  p.neck_pose = at::full({1, 1, 3}, -0.2);
  at::Tensor v1 = m1.Forward(p).vertices;
  EXPECT_TRUE(at::equal(v1, m2.Forward(p).vertices));
  EXPECT_TRUE(at::equal(v1, m3.Forward(p).vertices));
}

TEST(FlameModel, JawOpensAndEyesTurnAboutTheirJoints) {
  const FlameModel model =
      FlameModel::FromArrays(Synth().model, "synthetic").To(at::kCPU, at::kDouble);
  FlameRegions regions(Synth().regions, "synthetic");
  FlameParams p;
  p.jaw_pose = at::tensor({0.0, 0.0, 0.0, 0.3, 0.0, 0.0}, at::kDouble).reshape({1, 2, 3});
  const FlameOutput out = model.Forward(p);
  at::Tensor lips = regions.Get("lips");
  at::Tensor closed = out.vertices[0][0].index_select(0, lips);
  at::Tensor open = out.vertices[0][1].index_select(0, lips);
  at::Tensor dy = open.select(1, 1) - closed.select(1, 1);
  // Some lip vertices drop by more than 1 cm (the lower lip), some stay (the upper).
  EXPECT_LT(dy.min().item<double>(), -0.01);
  EXPECT_LT(dy.abs().min().item<double>(), 1e-4);
  at::Tensor forehead = regions.Get("forehead");
  EXPECT_LT((out.vertices[0][1] - out.vertices[0][0])
                .index_select(0, forehead)
                .abs()
                .max()
                .item<double>(),
            1e-12);

  // Eye joints sit at the eyeball centres; an eye rotation keeps every
  // eyeball vertex at its distance from the joint and moves the pupil.
  at::Tensor j = model.TemplateJoints();
  for (int side = 0; side < 2; ++side) {
    at::Tensor ball = regions.Get(side == 0 ? "left_eyeball" : "right_eyeball");
    at::Tensor c = model.v_template().index_select(0, ball).mean(0);
    EXPECT_LT((c - j[3 + side]).abs().max().item<double>(), 1e-12);
    FlameParams e;
    (side == 0 ? e.left_eye_pose : e.right_eye_pose) =
        at::tensor({0.0, 0.4, 0.0}, at::kDouble).reshape({1, 1, 3});
    at::Tensor v = model.Forward(e).vertices[0][0].index_select(0, ball);
    at::Tensor r0 = (model.v_template().index_select(0, ball) - j[3 + side]).norm(2, 1);
    EXPECT_LT(((v - j[3 + side]).norm(2, 1) - r0).abs().max().item<double>(), 1e-12);
    EXPECT_GT((v - model.v_template().index_select(0, ball)).abs().max().item<double>(), 0.003);
  }
}

TEST(FlameModel, ExpressionsMoveLipsAndBrows) {
  const FlameModel model = FlameModel::FromArrays(Synth().model, "synthetic");
  FlameRegions regions(Synth().regions, "synthetic");
  auto displacement = [&](int k, const char* region) {
    FlameParams p;
    p.expression = at::zeros({1, 1, 50});
    p.expression[0][0][k] = 2.0;
    at::Tensor d = model.Forward(p).vertices[0][0] - model.v_template();
    return d.index_select(0, regions.Get(region)).norm(2, 1).max().item<double>();
  };
  EXPECT_GT(displacement(0, "lips"), 0.005);      // open lips
  EXPECT_GT(displacement(1, "lips"), 0.003);      // smile
  EXPECT_GT(displacement(2, "forehead"), 0.003);  // raise brows
  EXPECT_LT(displacement(2, "lips"), 0.001);
}

TEST(FlameModel, DifferentiableInAllInputs) {
  const FlameModel model = FlameModel::FromArrays(Synth().model, "synthetic");
  FlameParams p;
  p.shape = at::zeros({1, 100}).requires_grad_(true);
  p.expression = at::zeros({1, 2, 50}).requires_grad_(true);
  p.neck_pose = at::zeros({1, 2, 3}).requires_grad_(true);
  p.jaw_pose = at::full({1, 2, 3}, 0.1).requires_grad_(true);
  at::Tensor w = at::randn({1, 2, 5023, 3});
  (model.Forward(p).vertices * w).sum().backward();
  for (const at::Tensor* t : {&p.shape, &p.expression, &p.neck_pose, &p.jaw_pose}) {
    ASSERT_TRUE(t->grad().defined());
    EXPECT_TRUE(at::isfinite(t->grad()).all().item<bool>());
    EXPECT_GT(t->grad().abs().max().item<double>(), 0);
  }
  // Through rotation matrices from 6D.
  at::Tensor six =
      MatrixToSixD(at::eye(3).expand({1, 2, 5, 3, 3})).contiguous().requires_grad_(true);
  model.ForwardRotations(at::zeros({1, 100}), at::zeros({1, 2, 50}), SixDToMatrix(six))
      .vertices.sum()
      .backward();
  EXPECT_TRUE(at::isfinite(six.grad()).all().item<bool>());
}

TEST(FlameModel, LoadingErrorsNameTheProblem) {
  io::TensorMap good = Synth().model;
  {
    io::TensorMap a = good;
    a.erase("posedirs");
    const std::string msg = ErrorOf(a);
    EXPECT_NE(msg.find("bad.npz"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'posedirs' is missing"), std::string::npos) << msg;
  }
  {
    io::TensorMap a = good;
    a["v_template"] = at::zeros({5000, 3}, at::kDouble);
    EXPECT_NE(ErrorOf(a).find("'v_template' has shape [5000, 3], expected (5023, 3)"),
              std::string::npos)
        << ErrorOf(a);
  }
  {
    io::TensorMap a = good;
    a["shapedirs"] = good.at("shapedirs").slice(2, 0, 320);
    EXPECT_NE(ErrorOf(a).find("'shapedirs' has 320 components"), std::string::npos) << ErrorOf(a);
  }
  {
    io::TensorMap a = good;
    a["posedirs"] = at::zeros({5023, 36}, at::kDouble);
    EXPECT_NE(ErrorOf(a).find("'posedirs' has shape [5023, 36]"), std::string::npos) << ErrorOf(a);
  }
  {
    io::TensorMap a = good;
    a["f"] = good.at("f").clone();
    a["f"][17][1] = 5023;
    EXPECT_NE(ErrorOf(a).find("'f' has vertex indices in [0, 5023], outside [0, 5023)"),
              std::string::npos)
        << ErrorOf(a);
    a["f"][17][1] = -1;
    EXPECT_NE(ErrorOf(a).find("outside [0, 5023)"), std::string::npos) << ErrorOf(a);
  }
  {
    io::TensorMap a = good;
    a["kintree_table"] = at::tensor({-1, 0, 3, 1, 1, 0, 1, 2, 3, 4}, at::kLong).reshape({2, 5});
    EXPECT_NE(ErrorOf(a).find("gives joint 2 the parent 3"), std::string::npos) << ErrorOf(a);
  }
  {
    io::TensorMap a = good;
    a["weights"] = good.at("weights").to(at::kLong);
    EXPECT_NE(ErrorOf(a).find("'weights' must be floating point"), std::string::npos) << ErrorOf(a);
  }
  {
    io::TensorMap a = good;
    a["J_regressor"] = good.at("J_regressor").clone();
    a["J_regressor"][0][0] = std::nan("");
    EXPECT_NE(ErrorOf(a).find("NaN"), std::string::npos) << ErrorOf(a);
  }
  // The official root parent 2^32 - 1 (uint32 in the pkl) is accepted.
  io::TensorMap a = good;
  a["kintree_table"] =
      at::tensor(std::vector<int64_t>{4294967295LL, 0, 1, 1, 1, 0, 1, 2, 3, 4}, at::kLong)
          .reshape({2, 5});
  EXPECT_NO_THROW(FlameModel::FromArrays(a, "ok"));
  // A missing file names itself.
  try {
    FlameModel::Load("/nonexistent/flame.npz");
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/flame.npz"), std::string::npos);
  }
}

TEST(FlameRegions, LoadAndErrors) {
  TempDir tmp;
  const auto& r = Synth().regions;
  io::WriteNpz(tmp.Path("regions.npz"), io::TensorMap(r.begin(), r.end()));
  const FlameRegions regions = FlameRegions::Load(tmp.Path("regions.npz"));
  for (const char* name : {"lips", "eye_region", "forehead", "nose", "face", "scalp", "neck",
                           "left_eyeball", "right_eyeball", "boundary"})
    EXPECT_TRUE(regions.Has(name)) << name;
  EXPECT_EQ(regions.Get("eye_region").numel(), 751);
  EXPECT_EQ(regions.Get("forehead").numel(), 133);
  EXPECT_EQ(regions.Get("left_eyeball").numel(), 546);
  const int64_t both = regions.Union({"eye_region", "forehead"}).numel();
  EXPECT_LE(both, 751 + 133);
  EXPECT_GE(both, 751);
  EXPECT_THROW(regions.Get("elbow"), Error);

  io::TensorMap bad(r.begin(), r.end());
  bad["lips"] = at::tensor({0, 5, 5023}, at::kLong);
  io::WriteNpz(tmp.Path("bad.npz"), bad);
  try {
    FlameRegions::Load(tmp.Path("bad.npz"));
    ADD_FAILURE();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad.npz"), std::string::npos) << msg;
    EXPECT_NE(msg.find("region 'lips' has vertex indices in [0, 5023], outside [0, 5023)"),
              std::string::npos)
        << msg;
  }
  bad["lips"] = at::zeros({3, 2}, at::kLong);
  io::WriteNpz(tmp.Path("bad2.npz"), bad);
  EXPECT_THROW(FlameRegions::Load(tmp.Path("bad2.npz")), Error);
}

}  // namespace
}  // namespace ethead::flame
