#include "ethead/flame/gltf_export.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <vector>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/io/file_util.h"

namespace ethead::flame {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the glTF buffer is written from host memory: little-endian hosts only");

using Json = nlohmann::json;
using Vec3 = std::array<double, 3>;
using Mat3 = std::array<double, 9>;  // row-major

constexpr int kFloat = 5126, kUnsignedInt = 5125, kUnsignedByte = 5121;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;
const char* const kJointNames[kNumJoints] = {"root", "neck", "jaw", "left_eye", "right_eye"};

// Rodrigues' formula in double, with the series near zero angle.
Mat3 Rodrigues(const Vec3& a) {
  const double t2 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2], t = std::sqrt(t2);
  double s, c;  // sin(t)/t, (1-cos t)/t^2
  if (t < 1e-6) {
    s = 1 - t2 / 6;
    c = 0.5 - t2 / 24;
  } else {
    s = std::sin(t) / t;
    c = (1 - std::cos(t)) / t2;
  }
  const double x = a[0], y = a[1], z = a[2];
  return {1 - c * (y * y + z * z), -s * z + c * x * y,      s * y + c * x * z,
          s * z + c * x * y,       1 - c * (x * x + z * z), -s * x + c * y * z,
          -s * y + c * x * z,      s * x + c * y * z,       1 - c * (x * x + y * y)};
}

// Unit quaternion (x, y, z, w), glTF's order, of an axis-angle rotation.
std::array<double, 4> Quaternion(const Vec3& a) {
  const double t = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  const double s = t < 1e-6 ? 0.5 - t * t / 48 : std::sin(t / 2) / t;  // sin(t/2)/t
  std::array<double, 4> q{a[0] * s, a[1] * s, a[2] * s, std::cos(t / 2)};
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (double& v : q) v /= n;
  return q;
}

Vec3 Apply(const Mat3& r, const Vec3& v) {
  return {r[0] * v[0] + r[1] * v[1] + r[2] * v[2], r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
          r[6] * v[0] + r[7] * v[1] + r[8] * v[2]};
}

// The binary buffer with its bufferViews and accessors.
class BufferBuilder {
 public:
  // Appends `bytes` as one bufferView (4-byte aligned); returns its index.
  int View(const void* data, size_t bytes, int target) {
    while (bin_.size() % 4 != 0) bin_.push_back('\0');
    Json v = {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", bytes}};
    if (target != 0) v["target"] = target;
    bin_.append(static_cast<const char*>(data), bytes);
    views_.push_back(v);
    return static_cast<int>(views_.size()) - 1;
  }
  int Accessor(int view, size_t byte_offset, int component, size_t count, const char* type,
               const std::vector<float>* values = nullptr, int width = 0) {
    Json a = {{"bufferView", view}, {"componentType", component}, {"count", count}, {"type", type}};
    if (byte_offset != 0) a["byteOffset"] = byte_offset;
    if (values != nullptr) {  // min/max of the float32 values, per component
      std::vector<float> lo(width, std::numeric_limits<float>::infinity()),
          hi(width, -std::numeric_limits<float>::infinity());
      const float* p = values->data() + byte_offset / sizeof(float);
      for (size_t i = 0; i < count; ++i)
        for (int k = 0; k < width; ++k) {
          lo[k] = std::min(lo[k], p[i * width + k]);
          hi[k] = std::max(hi[k], p[i * width + k]);
        }
      a["min"] = lo;
      a["max"] = hi;
    }
    accessors_.push_back(a);
    return static_cast<int>(accessors_.size()) - 1;
  }
  std::string& bin() { return bin_; }
  Json& views() { return views_; }
  Json& accessors() { return accessors_; }

 private:
  std::string bin_;
  Json views_ = Json::array(), accessors_ = Json::array();
};

const char kBase64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";

uint32_t ReadU32(const std::string& b, size_t at) {
  uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

void AppendU32(std::string* out, uint32_t v) { out->append(reinterpret_cast<const char*>(&v), 4); }

}  // namespace

std::string Base64Encode(const std::string& bytes) {
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (p[i] << 16) | (p[i + 1] << 8) | p[i + 2];
    for (int s = 18; s >= 0; s -= 6) out.push_back(kBase64[(v >> s) & 63]);
  }
  if (i < bytes.size()) {
    const bool two = i + 1 < bytes.size();
    const uint32_t v = (p[i] << 16) | (two ? p[i + 1] << 8 : 0);
    out.push_back(kBase64[(v >> 18) & 63]);
    out.push_back(kBase64[(v >> 12) & 63]);
    out.push_back(two ? kBase64[(v >> 6) & 63] : '=');
    out.push_back('=');
  }
  return out;
}

GltfFormat ParseGltfFormat(const std::string& name) {
  if (name == "gltf") return GltfFormat::kGltf;
  if (name == "glb") return GltfFormat::kGlb;
  ETHEAD_FAIL("unknown glTF format '", name, "' (expected gltf or glb)");
}

std::string GltfBytes(const FlameModel& model, const FlameSequence& seq, GltfFormat format,
                      bool zero_pose, const std::string& origin, GltfStats* stats) {
  c10::InferenceMode guard;
  const int64_t T = seq.frames();
  ETHEAD_CHECK(T >= 1, origin, ": the sequence has no frames");
  ETHEAD_CHECK(T <= kMaxGltfFrames, origin, ": ", T, " frames is more than one glTF file holds (",
               kMaxGltfFrames, ", 4 hours at 25 fps)");
  ETHEAD_CHECK(std::isfinite(seq.fps) && seq.fps > 0, origin, ": fps ", seq.fps,
               " is not positive");
  auto f64 = [&](const at::Tensor& t, const char* name, std::vector<int64_t> shape) {
    ETHEAD_CHECK(t.defined() && t.sizes() == at::IntArrayRef(shape), origin, ": '", name,
                 "' must have shape ", at::IntArrayRef(shape), ", got ",
                 t.defined() ? t.sizes() : at::IntArrayRef{});
    at::Tensor d = t.to(at::kCPU, at::kDouble).contiguous();
    ETHEAD_CHECK(at::isfinite(d).all().item<bool>(), origin, ": '", name,
                 "' holds a non-finite value (NaN or infinity)");
    return d;
  };
  const at::Tensor exp = f64(seq.exp, "exp", {T, kNumExpression});
  const at::Tensor jaw = f64(seq.jaw, "jaw", {T, 3});
  const at::Tensor neck =
      zero_pose ? at::zeros({T, 3}, at::kDouble) : f64(seq.neck, "neck", {T, 3});
  const at::Tensor shape = f64(seq.shape.reshape({-1}), "shape", {kNumShape});

  // The model's float64 originals (official layout).
  const io::TensorMap arrays = model.ToArrays();
  const at::Tensor v_template = arrays.at("v_template");                    // (V, 3)
  const at::Tensor shapedirs = arrays.at("shapedirs");                      // (V, 3, >=350)
  const at::Tensor posedirs = arrays.at("posedirs");                        // (V, 3, 36)
  const at::Tensor j_regressor = arrays.at("J_regressor").to(at::kDouble);  // (5, V)
  const at::Tensor lbs = arrays.at("weights").to(at::kDouble);              // (V, 5)
  const at::Tensor faces = arrays.at("f").to(at::kLong);                    // (F, 3)
  const at::Tensor parents = arrays.at("kintree_table")[0].to(at::kLong);
  const int64_t V = v_template.size(0), F = faces.size(0);
  ETHEAD_CHECK(shapedirs.size(2) >= kShapeSpace + kNumExpression, origin,
               ": the model has fewer than 50 expression components");
  ETHEAD_CHECK(V <= std::numeric_limits<uint32_t>::max(), origin, ": too many vertices");

  // Shaped mesh, its joints, and the expression directions of mesh and joints.
  const at::Tensor v_shaped =
      v_template + at::matmul(shapedirs.slice(2, 0, kNumShape), shape);  // (V, 3)
  const at::Tensor expr_dirs =
      shapedirs.slice(2, kShapeSpace, kShapeSpace + kNumExpression).permute({2, 0, 1});  // (E,V,3)
  const at::Tensor pose_dirs = posedirs.permute({2, 0, 1});      // (36, V, 3)
  const at::Tensor j_rest = at::matmul(j_regressor, v_shaped);   // (5, 3)
  const at::Tensor j_expr = at::matmul(j_regressor, expr_dirs);  // (E, 5, 3)
  const at::Tensor j_frames =
      (j_rest.reshape({1, -1}) + at::matmul(exp, j_expr.reshape({kNumExpression, -1})))
          .reshape({T, kNumJoints, 3})
          .contiguous();  // (T, 5, 3): the joints of every frame
  std::vector<int64_t> parent(kNumJoints);
  for (int64_t j = 0; j < kNumJoints; ++j) parent[j] = parents[j].item<int64_t>();

  BufferBuilder buf;
  // Indices.
  std::vector<uint32_t> idx(F * 3);
  {
    const at::Tensor fc = faces.contiguous();
    const int64_t* pf = fc.data_ptr<int64_t>();
    for (int64_t i = 0; i < F * 3; ++i) idx[i] = static_cast<uint32_t>(pf[i]);
  }
  const int acc_idx = buf.Accessor(buf.View(idx.data(), idx.size() * 4, kElementArrayBuffer), 0,
                                   kUnsignedInt, idx.size(), "SCALAR");
  // Positions and normals of the shaped mesh.
  auto floats = [](const at::Tensor& t) {
    const at::Tensor c = t.to(at::kFloat).contiguous();
    return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  };
  const std::vector<float> pos = floats(v_shaped);
  const int acc_pos = buf.Accessor(buf.View(pos.data(), pos.size() * 4, kArrayBuffer), 0, kFloat, V,
                                   "VEC3", &pos, 3);
  at::Tensor normals;
  {
    const at::Tensor a = v_shaped.index_select(0, faces.select(1, 0)),
                     b = v_shaped.index_select(0, faces.select(1, 1)),
                     c = v_shaped.index_select(0, faces.select(1, 2));
    const at::Tensor fn = at::cross(b - a, c - a, 1);
    normals = at::zeros_like(v_shaped);
    for (int k = 0; k < 3; ++k) normals.index_add_(0, faces.select(1, k), fn);
    const at::Tensor n = normals.norm(2, 1, true);
    // A vertex on no face (or only degenerate ones) gets +z: glTF wants unit normals.
    normals = at::where(n > 1e-15, normals / n.clamp_min(1e-15),
                        at::tensor({0.0, 0.0, 1.0}, at::kDouble).expand_as(normals));
  }
  const std::vector<float> nrm = floats(normals);
  const int acc_nrm =
      buf.Accessor(buf.View(nrm.data(), nrm.size() * 4, kArrayBuffer), 0, kFloat, V, "VEC3");
  // Skinning: the four largest weights of each vertex, renormalised.
  std::vector<uint8_t> joints(V * 4);
  std::vector<float> weights(V * 4);
  GltfStats st;
  {
    const at::Tensor w = lbs.contiguous();
    const double* pw = w.data_ptr<double>();
    for (int64_t v = 0; v < V; ++v) {
      std::array<int, kNumJoints> order{0, 1, 2, 3, 4};
      std::stable_sort(order.begin(), order.end(),
                       [&](int a, int b) { return pw[v * 5 + a] > pw[v * 5 + b]; });
      int nonzero = 0;
      for (int j = 0; j < kNumJoints; ++j) nonzero += pw[v * 5 + j] != 0;
      if (nonzero > 4) {
        ++st.vertices_over_four;
        st.dropped_weight = std::max(st.dropped_weight, pw[v * 5 + order[4]]);
      }
      double sum = 0;
      for (int k = 0; k < 4; ++k) sum += pw[v * 5 + order[k]];
      ETHEAD_CHECK(sum > 0, origin, ": vertex ", v, " has no skinning weight");
      float fsum = 0;
      for (int k = 0; k < 4; ++k) {
        weights[v * 4 + k] = static_cast<float>(pw[v * 5 + order[k]] / sum);
        // Unused slots (zero weight) name joint 0, as the specification asks.
        joints[v * 4 + k] = weights[v * 4 + k] == 0.0f ? 0 : static_cast<uint8_t>(order[k]);
        if (k > 0) fsum += weights[v * 4 + k];
      }
      // The largest weight takes the float32 rounding, so the four sum to 1.
      weights[v * 4] = 1.0f - fsum;
    }
  }
  if (st.vertices_over_four > 0)
    spdlog::warn(
        "{}: {} vertices have more than four skinning weights; glTF keeps four (largest "
        "dropped weight {:.3g}, renormalised)",
        origin, st.vertices_over_four, st.dropped_weight);
  const int acc_joints = buf.Accessor(buf.View(joints.data(), joints.size(), kArrayBuffer), 0,
                                      kUnsignedByte, V, "VEC4");
  const int acc_weights = buf.Accessor(buf.View(weights.data(), weights.size() * 4, kArrayBuffer),
                                       0, kFloat, V, "VEC4");
  // Inverse bind matrices: translation by -J_rest (column-major 4x4).
  std::vector<float> ibm(kNumJoints * 16, 0.0f);
  const at::Tensor jr = j_rest.contiguous();
  const double* pj = jr.data_ptr<double>();
  for (int64_t j = 0; j < kNumJoints; ++j) {
    float* m = &ibm[j * 16];
    m[0] = m[5] = m[10] = m[15] = 1.0f;
    for (int k = 0; k < 3; ++k) m[12 + k] = static_cast<float>(-pj[j * 3 + k]);
  }
  const int acc_ibm =
      buf.Accessor(buf.View(ibm.data(), ibm.size() * 4, 0), 0, kFloat, kNumJoints, "MAT4");

  // Animation data, frame by frame.
  std::vector<float> times(T), rot(kNumJoints * T * 4), trans(kNumJoints * T * 3);
  std::vector<float> raw_w(T * kGltfBasisTargets);  // each basis direction's coefficient
  const double* pe = exp.data_ptr<double>();
  const double* pjaw = jaw.data_ptr<double>();
  const double* pneck = neck.data_ptr<double>();
  const double* pjt = j_frames.data_ptr<double>();
  for (int64_t t = 0; t < T; ++t) {
    times[t] = static_cast<float>(static_cast<double>(t) / seq.fps);
    std::array<Vec3, kNumJoints> aa{};  // root and eyes: zero (ethead sequences)
    aa[1] = {pneck[t * 3], pneck[t * 3 + 1], pneck[t * 3 + 2]};
    aa[2] = {pjaw[t * 3], pjaw[t * 3 + 1], pjaw[t * 3 + 2]};
    float* w = &raw_w[t * kGltfBasisTargets];
    for (int64_t e = 0; e < kNumExpression; ++e)
      w[e] = static_cast<float>(pe[t * kNumExpression + e]);
    for (int64_t j = 0; j < kNumJoints; ++j) {
      const Mat3 r = Rodrigues(aa[j]);
      if (j >= 1)
        for (int k = 0; k < 9; ++k)
          w[kNumExpression + (j - 1) * 9 + k] = static_cast<float>(r[k] - (k % 4 == 0 ? 1.0 : 0.0));
      const std::array<double, 4> q = Quaternion(aa[j]);
      for (int k = 0; k < 4; ++k) rot[(j * T + t) * 4 + k] = static_cast<float>(q[k]);
      // Local translation J_j(t) - J_rest(parent) + R_j (J_rest(j) - J_j(t)):
      // with it, world(j) . inverseBind(j) is FLAME's G_j(t) . [I | -J_j(t)].
      Vec3 d;
      for (int k = 0; k < 3; ++k) d[k] = pj[j * 3 + k] - pjt[(t * kNumJoints + j) * 3 + k];
      const Vec3 rd = Apply(r, d);
      for (int k = 0; k < 3; ++k) {
        const double jp = parent[j] < 0 ? 0.0 : pj[parent[j] * 3 + k];
        trans[(j * T + t) * 3 + k] =
            static_cast<float>(pjt[(t * kNumJoints + j) * 3 + k] - jp + rd[k]);
      }
    }
  }
  // Morph targets: each basis direction D_m (the expression directions, then
  // the pose correctives) twice, as +s_m D_m and -s_m D_m with s_m the
  // largest |weight| it has in the sequence, so every animated weight lies in
  // [0, 1]: max(w, 0) / s_m on the first, max(-w, 0) / s_m on the second.
  // Importers that take [0, 1] as a weight's range (Blender's slider range,
  // Unity, Unreal) then play the sequence exactly.
  std::vector<double> scale(kGltfBasisTargets, 0.0);
  for (int64_t t = 0; t < T; ++t)
    for (int64_t m = 0; m < kGltfBasisTargets; ++m)
      scale[m] = std::max(scale[m], std::abs(double{raw_w[t * kGltfBasisTargets + m]}));
  for (double& v : scale)
    if (v == 0.0) v = 1.0;  // a direction the sequence never moves
  const at::Tensor basis = at::cat({expr_dirs, pose_dirs}, 0);  // (86, V, 3)
  std::vector<int> acc_targets;  // one bufferView each: vertex views are not shared
  for (int64_t m = 0; m < kGltfBasisTargets; ++m)
    for (const double sign : {1.0, -1.0}) {
      const std::vector<float> one = floats(basis[m] * (sign * scale[m]));
      acc_targets.push_back(buf.Accessor(buf.View(one.data(), one.size() * 4, kArrayBuffer), 0,
                                         kFloat, V, "VEC3", &one, 3));
    }
  std::vector<float> anim_w(T * kGltfMorphTargets);
  for (int64_t t = 0; t < T; ++t)
    for (int64_t m = 0; m < kGltfBasisTargets; ++m) {
      const double w = raw_w[t * kGltfBasisTargets + m] / scale[m];
      anim_w[t * kGltfMorphTargets + 2 * m] = static_cast<float>(std::max(w, 0.0));
      anim_w[t * kGltfMorphTargets + 2 * m + 1] = static_cast<float>(std::max(-w, 0.0));
    }
  const int view_times = buf.View(times.data(), times.size() * 4, 0);
  const int acc_times = buf.Accessor(view_times, 0, kFloat, T, "SCALAR", &times, 1);
  const int acc_anim_w = buf.Accessor(buf.View(anim_w.data(), anim_w.size() * 4, 0), 0, kFloat,
                                      anim_w.size(), "SCALAR");
  const int view_rot = buf.View(rot.data(), rot.size() * 4, 0);
  const int view_trans = buf.View(trans.data(), trans.size() * 4, 0);

  // The document.
  std::vector<std::string> basis_names;
  for (int64_t e = 0; e < kNumExpression; ++e) {
    char name[32];
    std::snprintf(name, sizeof(name), "exp_%02lld", static_cast<long long>(e));
    basis_names.push_back(name);
  }
  for (int64_t j = 1; j < kNumJoints; ++j)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c)
        basis_names.push_back(std::string("pose_") + kJointNames[j] + "_r" + std::to_string(r) +
                              "c" + std::to_string(c));
  Json target_names = Json::array(), targets_json = Json::array(), scales = Json::array();
  for (int64_t m = 0; m < kGltfBasisTargets; ++m) {
    target_names.push_back(basis_names[m] + "_pos");
    target_names.push_back(basis_names[m] + "_neg");
    scales.push_back(scale[m]);
  }
  for (int a : acc_targets) targets_json.push_back({{"POSITION", a}});
  Json nodes = Json::array();
  nodes.push_back({{"name", "flame_head"}, {"mesh", 0}, {"skin", 0}});
  for (int64_t j = 0; j < kNumJoints; ++j) {
    Json n = {{"name", kJointNames[j]}};
    std::vector<double> tr(3);
    for (int k = 0; k < 3; ++k)
      tr[k] = static_cast<float>(pj[j * 3 + k] - (parent[j] < 0 ? 0.0 : pj[parent[j] * 3 + k]));
    n["translation"] = tr;
    Json children = Json::array();
    for (int64_t c = 0; c < kNumJoints; ++c)
      if (parent[c] == j) children.push_back(1 + c);
    if (!children.empty()) n["children"] = children;
    nodes.push_back(n);
  }
  Json samplers = Json::array(), channels = Json::array();
  samplers.push_back({{"input", acc_times}, {"output", acc_anim_w}, {"interpolation", "LINEAR"}});
  channels.push_back({{"sampler", 0}, {"target", {{"node", 0}, {"path", "weights"}}}});
  for (int64_t j = 0; j < kNumJoints; ++j) {
    const int acc_r = buf.Accessor(view_rot, j * T * 16, kFloat, T, "VEC4");
    const int acc_t = buf.Accessor(view_trans, j * T * 12, kFloat, T, "VEC3");
    samplers.push_back({{"input", acc_times}, {"output", acc_r}, {"interpolation", "LINEAR"}});
    channels.push_back(
        {{"sampler", samplers.size() - 1}, {"target", {{"node", 1 + j}, {"path", "rotation"}}}});
    samplers.push_back({{"input", acc_times}, {"output", acc_t}, {"interpolation", "LINEAR"}});
    channels.push_back(
        {{"sampler", samplers.size() - 1}, {"target", {{"node", 1 + j}, {"path", "translation"}}}});
  }
  Json skin_joints = Json::array();
  for (int64_t j = 0; j < kNumJoints; ++j) skin_joints.push_back(1 + j);
  while (buf.bin().size() % 4 != 0) buf.bin().push_back('\0');
  const std::string& bin = buf.bin();

  Json doc;
  doc["asset"] = {{"version", "2.0"}, {"generator", "ethead export (docs/gltf.md)"}};
  doc["extras"] = {{"fps", seq.fps},
                   {"frames", T},
                   {"morph_targets",
                    "exp_00..exp_49: FLAME expression basis; pose_<joint>_rXcY: FLAME pose "
                    "correctives, coefficient (R_joint - I)[X][Y]; each as <name>_pos = "
                    "+scale D and <name>_neg = -scale D, weights max(+-coefficient, 0) / scale "
                    "in [0, 1]"},
                   {"morph_target_scales", scales}};
  doc["scene"] = 0;
  // The rate and length also where importers keep a scene's custom properties.
  doc["scenes"] = Json::array(
      {{{"name", "ethead"}, {"nodes", {0, 1}}, {"extras", {{"fps", seq.fps}, {"frames", T}}}}});
  doc["nodes"] = nodes;
  doc["meshes"] = Json::array({{{"name", "flame"},
                                {"primitives", Json::array({{{"attributes",
                                                              {{"POSITION", acc_pos},
                                                               {"NORMAL", acc_nrm},
                                                               {"JOINTS_0", acc_joints},
                                                               {"WEIGHTS_0", acc_weights}}},
                                                             {"indices", acc_idx},
                                                             {"mode", 4},
                                                             {"targets", targets_json}}})},
                                {"weights", std::vector<float>(kGltfMorphTargets, 0.0f)},
                                {"extras", {{"targetNames", target_names}}}}});
  doc["skins"] = Json::array({{{"name", "flame"},
                               {"inverseBindMatrices", acc_ibm},
                               {"skeleton", 1},
                               {"joints", skin_joints}}});
  doc["animations"] =
      Json::array({{{"name", "sequence"}, {"samplers", samplers}, {"channels", channels}}});
  doc["bufferViews"] = buf.views();
  doc["accessors"] = buf.accessors();
  Json buffer = {{"byteLength", bin.size()}};

  std::string out;
  if (format == GltfFormat::kGltf) {
    buffer["uri"] = "data:application/octet-stream;base64," + Base64Encode(bin);
    doc["buffers"] = Json::array({buffer});
    out = doc.dump(1) + "\n";
  } else {
    doc["buffers"] = Json::array({buffer});
    std::string json = doc.dump();
    while (json.size() % 4 != 0) json.push_back(' ');  // JSON chunk padded with spaces
    const uint64_t total = 12 + 8 + json.size() + 8 + bin.size();
    ETHEAD_CHECK(total <= std::numeric_limits<uint32_t>::max(), origin,
                 ": the GLB would exceed 4 GiB");
    out.reserve(total);
    out.append("glTF");
    AppendU32(&out, 2);
    AppendU32(&out, static_cast<uint32_t>(total));
    AppendU32(&out, static_cast<uint32_t>(json.size()));
    out.append("JSON");
    out.append(json);
    AppendU32(&out, static_cast<uint32_t>(bin.size()));
    out.append(std::string("BIN\0", 4));
    out.append(bin);
  }
  st.bytes = static_cast<int64_t>(out.size());
  if (stats != nullptr) *stats = st;
  return out;
}

GltfStats WriteGltf(const std::string& path, const FlameModel& model, const FlameSequence& seq,
                    GltfFormat format, bool zero_pose) {
  GltfStats st;
  const std::string bytes = GltfBytes(model, seq, format, zero_pose, path, &st);
  io::WriteFileAtomic(path, bytes);
  return st;
}

void CheckGlb(const std::string& b, const std::string& origin) {
  ETHEAD_CHECK(b.size() >= 20 && b.compare(0, 4, "glTF") == 0, origin,
               ": not a GLB file (a .glb starts with the 4 bytes 'glTF')");
  ETHEAD_CHECK(ReadU32(b, 4) == 2, origin, ": GLB version ", ReadU32(b, 4), ", expected 2");
  ETHEAD_CHECK(ReadU32(b, 8) == b.size(), origin, ": the GLB header says ", ReadU32(b, 8),
               " bytes but the file has ", b.size(), " (truncated?)");
  const uint32_t json_len = ReadU32(b, 12);
  ETHEAD_CHECK(b.compare(16, 4, "JSON") == 0, origin, ": the first GLB chunk is not JSON");
  ETHEAD_CHECK(json_len % 4 == 0 && 20 + static_cast<uint64_t>(json_len) <= b.size(), origin,
               ": the GLB JSON chunk length ", json_len, " does not fit the file");
  size_t at = 20 + json_len;
  while (at < b.size()) {
    ETHEAD_CHECK(at + 8 <= b.size(), origin, ": a GLB chunk header is cut off at byte ", at);
    const uint64_t len = ReadU32(b, at);
    ETHEAD_CHECK(len % 4 == 0 && at + 8 + len <= b.size(), origin, ": the GLB chunk at byte ", at,
                 " (", len, " bytes) does not fit the file");
    at += 8 + len;
  }
  Json doc;
  try {
    doc = Json::parse(b.substr(20, json_len));
  } catch (const Json::exception& e) {
    ETHEAD_FAIL(origin, ": the GLB JSON chunk is not valid JSON: ", e.what());
  }
  ETHEAD_CHECK(doc.is_object() && doc.contains("asset") && doc["asset"].is_object() &&
                   doc["asset"].value("version", "") == "2.0",
               origin, ": not a glTF 2.0 document (asset.version must be \"2.0\")");
}

}  // namespace ethead::flame
