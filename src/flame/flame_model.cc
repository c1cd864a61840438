#include "ethead/flame/flame_model.h"

#include <ATen/ATen.h>

#include "ethead/core/error.h"
#include "ethead/flame/rotations.h"

namespace ethead::flame {
namespace {

std::string Shape(const at::Tensor& t) { return StrCat(t.sizes()); }

at::Tensor GetArray(const io::TensorMap& arrays, const std::string& name,
                    const std::string& origin) {
  auto it = arrays.find(name);
  ETHEAD_CHECK(it != arrays.end(), origin, ": FLAME array '", name,
               "' is missing (a FLAME model .npz needs v_template, shapedirs, posedirs, "
               "J_regressor, weights, kintree_table and f; see scripts/convert_flame.py)");
  return it->second;
}

at::Tensor FloatArray(const io::TensorMap& arrays, const std::string& name,
                      const std::string& origin, std::vector<int64_t> shape) {
  at::Tensor t = GetArray(arrays, name, origin);
  bool ok = t.dim() == static_cast<int64_t>(shape.size());
  for (size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] < 0 || t.size(i) == shape[i];
  if (!ok) {
    std::string want = "(";
    for (size_t i = 0; i < shape.size(); ++i)
      want += (i ? ", " : "") + (shape[i] < 0 ? std::string("*") : std::to_string(shape[i]));
    ETHEAD_FAIL(origin, ": FLAME array '", name, "' has shape ", Shape(t), ", expected ",
                want + ")");
  }
  ETHEAD_CHECK(at::isFloatingType(t.scalar_type()), origin, ": FLAME array '", name,
               "' must be floating point, got ", t.scalar_type());
  t = t.to(at::kDouble).contiguous();
  ETHEAD_CHECK(at::isfinite(t).all().item<bool>(), origin, ": FLAME array '", name,
               "' contains NaN or infinite values");
  return t;
}

at::Tensor IntArray(const io::TensorMap& arrays, const std::string& name, const std::string& origin,
                    int64_t rows, int64_t cols) {
  at::Tensor t = GetArray(arrays, name, origin);
  ETHEAD_CHECK(t.dim() == 2 && (rows < 0 || t.size(0) == rows) && t.size(1) == cols, origin,
               ": FLAME array '", name, "' has shape ", Shape(t), ", expected (",
               rows < 0 ? std::string("*") : std::to_string(rows), ", ", cols, ")");
  ETHEAD_CHECK(!at::isFloatingType(t.scalar_type()) && t.scalar_type() != at::kBool, origin,
               ": FLAME array '", name, "' must hold integers, got ", t.scalar_type());
  return t.to(at::kLong).contiguous();
}

}  // namespace

FlameModel FlameModel::Load(const std::string& path) {
  return WithContext("loading FLAME model '" + path + "'",
                     [&] { return FromArrays(io::ReadNpz(path), path); });
}

FlameModel FlameModel::FromArrays(const io::TensorMap& arrays, const std::string& origin) {
  const int64_t V = kNumVertices, J = kNumJoints;
  FlameModel m;
  auto& s = m.source_;
  s["v_template"] = FloatArray(arrays, "v_template", origin, {V, 3});
  at::Tensor shapedirs = FloatArray(arrays, "shapedirs", origin, {V, 3, -1});
  ETHEAD_CHECK(shapedirs.size(2) >= kShapeSpace + kNumExpression, origin,
               ": FLAME array 'shapedirs' has ", shapedirs.size(2),
               " components, expected 300 shape + at least 50 expression (FLAME 2020 has 400)");
  s["shapedirs"] = shapedirs;

  at::Tensor posedirs = GetArray(arrays, "posedirs", origin);
  const auto pd = posedirs.sizes();
  if (pd.size() == 3 && pd[0] == V && pd[1] == 3 && pd[2] == kNumPoseFeatures) {
    posedirs = FloatArray(arrays, "posedirs", origin, {V, 3, kNumPoseFeatures});
  } else if (pd.size() == 2 && pd[0] == V * 3 && pd[1] == kNumPoseFeatures) {
    posedirs = FloatArray(arrays, "posedirs", origin, {V * 3, kNumPoseFeatures})
                   .reshape({V, 3, kNumPoseFeatures});
  } else if (pd.size() == 2 && pd[0] == kNumPoseFeatures && pd[1] == V * 3) {
    // smplx's buffer layout: reshape(posedirs, [-1, 36]).T
    posedirs = FloatArray(arrays, "posedirs", origin, {kNumPoseFeatures, V * 3})
                   .t()
                   .reshape({V, 3, kNumPoseFeatures});
  } else {
    ETHEAD_FAIL(origin, ": FLAME array 'posedirs' has shape ", Shape(posedirs),
                ", expected (5023, 3, 36), (15069, 36) or (36, 15069)");
  }
  s["posedirs"] = posedirs.contiguous();
  s["J_regressor"] = FloatArray(arrays, "J_regressor", origin, {J, V});
  s["weights"] = FloatArray(arrays, "weights", origin, {V, J});

  at::Tensor kintree = IntArray(arrays, "kintree_table", origin, 2, J);
  std::vector<int64_t> parents(J, -1);
  for (int64_t j = 0; j < J; ++j) {
    ETHEAD_CHECK(kintree[1][j].item<int64_t>() == j, origin,
                 ": FLAME array 'kintree_table' row 1 must list the joints 0..4 in order, got ",
                 kintree[1][j].item<int64_t>(), " at column ", j);
    if (j == 0) continue;  // the root's parent is stored as -1 or 2^32-1
    parents[j] = kintree[0][j].item<int64_t>();
    ETHEAD_CHECK(parents[j] >= 0 && parents[j] < j, origin,
                 ": FLAME array 'kintree_table' gives joint ", j, " the parent ", parents[j],
                 ", expected a joint in [0, ", j, ")");
  }
  at::Tensor k = kintree.clone();
  k[0][0] = -1;
  s["kintree_table"] = k;

  at::Tensor f = IntArray(arrays, "f", origin, -1, 3);
  ETHEAD_CHECK(f.size(0) > 0, origin, ": FLAME array 'f' has no faces");
  const int64_t lo = f.min().item<int64_t>(), hi = f.max().item<int64_t>();
  ETHEAD_CHECK(lo >= 0 && hi < V, origin, ": FLAME array 'f' has vertex indices in [", lo, ", ", hi,
               "], outside [0, ", V, ")");
  s["f"] = f;
  m.parent_list_ = parents;
  m.Build(c10::Device(c10::kCPU), c10::kFloat);
  return m;
}

io::TensorMap FlameModel::ToArrays() const { return source_; }

void FlameModel::Build(c10::Device device, c10::ScalarType dtype) {
  ETHEAD_CHECK(dtype == c10::kFloat || dtype == c10::kDouble,
               "FlameModel: dtype must be float32 or float64, got ", dtype);
  const auto& s = source_;
  const int64_t V = s.at("v_template").size(0);
  at::Tensor shapedirs = s.at("shapedirs");  // (V, 3, K)
  // Blend shapes are kept coordinate-major, (K, 3*V) with x of every vertex,
  // then y, then z, so that skinning works on (N, 3, V) rows that vectorise
  // over vertices.
  at::Tensor dirs = shapedirs.permute({2, 1, 0}).reshape({shapedirs.size(2), 3 * V});
  at::Tensor jreg = s.at("J_regressor");  // (5, V)
  // Joints are linear in v_shaped: regress the template and every direction
  // once instead of the shaped mesh of every frame.
  at::Tensor j_dirs =
      at::einsum("jv,kvc->kjc", {jreg, shapedirs.permute({2, 0, 1})}).reshape({-1, kNumJoints * 3});
  auto opts = at::TensorOptions().device(device).dtype(dtype);
  v_template_ = s.at("v_template").to(opts).contiguous();
  shape_dirs_ = dirs.slice(0, 0, kShapeSpace).to(opts).contiguous();
  expr_dirs_ = dirs.slice(0, kShapeSpace).to(opts).contiguous();
  pose_dirs_ =
      s.at("posedirs").permute({2, 1, 0}).reshape({kNumPoseFeatures, 3 * V}).to(opts).contiguous();
  v_template_cm_ = s.at("v_template").t().reshape({1, 3 * V}).to(opts).contiguous();
  j_template_ = at::matmul(jreg, s.at("v_template")).to(opts).contiguous();
  j_shape_dirs_ = j_dirs.slice(0, 0, kShapeSpace).to(opts).contiguous();
  j_expr_dirs_ = j_dirs.slice(0, kShapeSpace).to(opts).contiguous();
  weights_ = s.at("weights").to(opts).contiguous();
  faces_ = s.at("f").to(at::TensorOptions().device(device).dtype(at::kLong)).contiguous();
  parents_ = at::tensor(parent_list_, at::kLong);
}

FlameModel FlameModel::To(c10::Device device, c10::ScalarType dtype) const {
  FlameModel m;
  m.source_ = source_;
  m.parent_list_ = parent_list_;
  m.Build(device, dtype);
  return m;
}

at::Tensor FlameModel::TemplateJoints() const { return j_template_; }

FlameOutput FlameModel::Forward(const FlameParams& p) const {
  ETHEAD_CHECK(v_template_.defined(), "FlameModel::Forward: the model is not loaded");
  int64_t B = -1, T = -1;
  for (const at::Tensor* t : {&p.expression, &p.global_pose, &p.neck_pose, &p.jaw_pose,
                              &p.left_eye_pose, &p.right_eye_pose}) {
    if (t->defined() && t->dim() >= 2) {
      B = t->size(0);
      T = t->size(1);
      break;
    }
  }
  ETHEAD_CHECK(B >= 0,
               "FlameModel::Forward: give at least one of expression or the poses as a "
               "(B, T, C) tensor");
  auto opts = v_template_.options();
  auto pose = [&](const at::Tensor& t, const char* name) {
    if (!t.defined()) return at::zeros({B, T, 3}, opts);
    ETHEAD_CHECK(t.dim() == 3 && t.size(0) == B && t.size(1) == T && t.size(2) == 3,
                 "FlameModel::Forward: ", name, " must have shape (", B, ", ", T, ", 3), got ",
                 t.sizes());
    return t.to(opts);
  };
  at::Tensor aa = at::stack({pose(p.global_pose, "global_pose"), pose(p.neck_pose, "neck_pose"),
                             pose(p.jaw_pose, "jaw_pose"), pose(p.left_eye_pose, "left_eye_pose"),
                             pose(p.right_eye_pose, "right_eye_pose")},
                            2);  // (B, T, 5, 3)
  at::Tensor expr = p.expression.defined() ? p.expression : at::zeros({B, T, 0}, opts);
  return ForwardRotations(p.shape, expr, AxisAngleToMatrix(aa));
}

FlameOutput FlameModel::ForwardRotations(const at::Tensor& shape, const at::Tensor& expression,
                                         const at::Tensor& rotations) const {
  ETHEAD_CHECK(v_template_.defined(), "FlameModel::Forward: the model is not loaded");
  ETHEAD_CHECK(rotations.dim() == 5 && rotations.size(2) == kNumJoints && rotations.size(3) == 3 &&
                   rotations.size(4) == 3,
               "FlameModel::Forward: rotations must have shape (B, T, 5, 3, 3), got ",
               rotations.sizes());
  const int64_t B = rotations.size(0), T = rotations.size(1), N = B * T;
  const int64_t V = v_template_.size(0), J = kNumJoints;
  auto opts = v_template_.options();

  const at::Tensor expr = expression.defined() ? expression : at::zeros({B, T, 0}, opts);
  ETHEAD_CHECK(expr.dim() == 3 && expr.size(0) == B && expr.size(1) == T &&
                   expr.size(2) <= expr_dirs_.size(0),
               "FlameModel::Forward: expression must have shape (", B, ", ", T,
               ", E) with E <= ", expr_dirs_.size(0), ", got ", expr.sizes());
  // Shape offsets are computed per row of `shape` (per sequence when it is
  // (B, S): T times fewer products) and broadcast over the frames.
  at::Tensor betas;  // (B, 1, S) or (B, T, S)
  if (!shape.defined()) {
    betas = at::zeros({B, 1, 0}, opts);
  } else if (shape.dim() == 2 && shape.size(0) == B) {
    betas = shape.to(opts).unsqueeze(1);
  } else if (shape.dim() == 3 && shape.size(0) == B && shape.size(1) == T) {
    betas = shape.to(opts);
  } else {
    ETHEAD_FAIL("FlameModel::Forward: shape must have shape (", B, ", S) or (", B, ", ", T,
                ", S), got ", shape.sizes());
  }
  const int64_t S = betas.size(2), E = expr.size(2);
  ETHEAD_CHECK(S <= kShapeSpace, "FlameModel::Forward: at most 300 shape coefficients, got ", S);
  at::Tensor psi = expr.to(opts).reshape({B, T, E});

  // Blend shapes, and the joints regressed from the shaped mesh (linear, so
  // from the pre-regressed directions).
  at::Tensor v_shaped = (v_template_cm_ + at::matmul(betas, shape_dirs_.slice(0, 0, S)) +
                         at::matmul(psi, expr_dirs_.slice(0, 0, E)))
                            .reshape({N, 3 * V});
  at::Tensor joints =
      (j_template_.reshape({1, J * 3}) + at::matmul(betas, j_shape_dirs_.slice(0, 0, S)) +
       at::matmul(psi, j_expr_dirs_.slice(0, 0, E)))
          .reshape({N, J * 3});
  joints = joints.reshape({N, J, 3});

  at::Tensor rot = rotations.to(opts).reshape({N, J, 3, 3});
  at::Tensor ident = at::eye(3, opts);
  at::Tensor pose_feature = (rot.slice(1, 1) - ident).reshape({N, (J - 1) * 9});
  at::Tensor v_posed = (v_shaped + at::matmul(pose_feature, pose_dirs_)).reshape({N, 3, V});

  // Kinematic chain: world rotation and translation of every joint.
  std::vector<at::Tensor> g_rot(J), g_t(J);
  for (int64_t j = 0; j < J; ++j) {
    at::Tensor r_j = rot.select(1, j);
    if (j == 0) {
      g_rot[0] = r_j;
      g_t[0] = joints.select(1, 0);
      continue;
    }
    const int64_t pj = parent_list_[j];
    at::Tensor rel = joints.select(1, j) - joints.select(1, pj);  // (N, 3)
    g_rot[j] = at::matmul(g_rot[pj], r_j);
    g_t[j] = at::matmul(g_rot[pj], rel.unsqueeze(-1)).squeeze(-1) + g_t[pj];
  }
  at::Tensor G_r = at::stack(g_rot, 1);         // (N, J, 3, 3)
  at::Tensor posed_joints = at::stack(g_t, 1);  // (N, J, 3)
  // Relative transforms: x -> G_r (x - J_rest) + G_t, as 3x4 matrices.
  at::Tensor A_t = posed_joints - at::matmul(G_r, joints.unsqueeze(-1)).squeeze(-1);
  at::Tensor A = at::cat({G_r, A_t.unsqueeze(-1)}, -1);  // (N, J, 3, 4)
  // Blended per-vertex transforms as one GEMM: (N*12, J) x (J, V) -> (N, 3, 4, V).
  at::Tensor Tv =
      at::matmul(A.permute({0, 2, 3, 1}).reshape({N * 12, J}), weights_.t()).reshape({N, 3, 4, V});
  at::Tensor skinned = Tv.select(2, 3);
  for (int64_t k = 0; k < 3; ++k)
    skinned = at::addcmul(skinned, Tv.select(2, k), v_posed.slice(1, k, k + 1));  // (N, 3, V)
  at::Tensor verts = skinned.transpose(1, 2).contiguous();                        // (N, V, 3)

  FlameOutput out;
  out.vertices = verts.reshape({B, T, V, 3});
  out.joints = posed_joints.reshape({B, T, J, 3});
  return out;
}

}  // namespace ethead::flame
