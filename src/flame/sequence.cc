#include "ethead/flame/sequence.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <functional>
#include <memory>
#include <vector>

#include "ethead/core/error.h"
#include "ethead/core/progress.h"
#include "ethead/flame/mesh_export.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy.h"
#include "ethead/io/npy_header.h"
#include "ethead/io/tensor_checks.h"

namespace ethead::flame {
namespace {

at::Tensor Member(const io::TensorMap& m, const std::string& name, const std::string& path,
                  int64_t rows, int64_t cols) {
  at::Tensor t = io::NpzGet(m, name, path);
  ETHEAD_CHECK(at::isFloatingType(t.scalar_type()), path, ": member '", name,
               "' must be floating point, got ", t.scalar_type());
  ETHEAD_CHECK(t.dim() == 2 && (rows < 0 || t.size(0) == rows) && t.size(1) == cols, path,
               ": member '", name, "' has shape ", t.sizes(), ", expected [",
               rows < 0 ? std::string("T") : std::to_string(rows), ",", cols, "]");
  t = t.to(at::kFloat).contiguous();
  ETHEAD_CHECK(at::isfinite(t).all().item<bool>(), path, ": member '", name,
               "' contains NaN or infinite values");
  return t;
}

}  // namespace

FlameSequence ReadFlameSequence(const std::string& path) {
  const io::TensorMap m = io::ReadNpz(path);
  FlameSequence s;
  s.exp = Member(m, "exp", path, -1, kNumExpression);
  const int64_t T = s.exp.size(0);
  ETHEAD_CHECK(T > 0, path, ": member 'exp' has no frames");
  ETHEAD_CHECK(T <= kMaxSequenceFrames, path, ": member 'exp' declares ", T,
               " frames, more than the limit of ", kMaxSequenceFrames,
               " (4 hours at 25 fps; docs/reliability.md)");
  s.jaw = Member(m, "jaw", path, T, 3);
  s.neck = Member(m, "neck", path, T, 3);
  at::Tensor shape = io::NpzGet(m, "shape", path);
  ETHEAD_CHECK(at::isFloatingType(shape.scalar_type()) && shape.numel() == kNumShape &&
                   (shape.dim() == 1 || (shape.dim() == 2 && shape.size(0) == 1)),
               path, ": member 'shape' has shape ", shape.sizes(), " and type ",
               shape.scalar_type(), ", expected a float [100]");
  s.shape = shape.reshape({kNumShape}).to(at::kFloat).contiguous();
  ETHEAD_CHECK(at::isfinite(s.shape).all().item<bool>(), path,
               ": member 'shape' contains NaN or infinite values");
  at::Tensor fps = io::NpzGet(m, "fps", path);
  ETHEAD_CHECK(fps.numel() == 1, path, ": member 'fps' must be a scalar, got shape ", fps.sizes());
  s.fps = fps.to(at::kDouble).item<double>();
  ETHEAD_CHECK(std::isfinite(s.fps) && s.fps > 0, path, ": member 'fps' is ", s.fps,
               ", expected a positive frame rate");
  return s;
}

void WriteFlameSequence(const std::string& path, const FlameSequence& seq,
                        const at::Tensor& vertices) {
  io::TensorMap m;
  m["exp"] = seq.exp.to(at::kFloat);
  m["jaw"] = seq.jaw.to(at::kFloat);
  m["neck"] = seq.neck.to(at::kFloat);
  m["shape"] = seq.shape.to(at::kFloat).reshape({-1});
  m["fps"] = at::scalar_tensor(seq.fps, at::kDouble);
  if (vertices.defined()) m["vertices"] = vertices.to(at::kFloat);
  io::WriteNpz(path, m);
}

SkinnedFrames SkinFrames(const FlameModel& model, const at::Tensor& exp, const at::Tensor& jaw,
                         const at::Tensor& neck, const at::Tensor& shape, int64_t chunk_frames,
                         bool progress) {
  c10::InferenceMode guard;
  ETHEAD_CHECK(chunk_frames > 0, "SkinFrames: chunk_frames must be positive");
  const int64_t T = exp.size(0);
  ETHEAD_CHECK(T > 0, "SkinFrames: the sequence has no frames");
  auto opts = at::TensorOptions().device(model.device()).dtype(model.dtype());
  std::vector<at::Tensor> vertices, joints;
  std::unique_ptr<Progress> bar;
  if (progress) bar = std::make_unique<Progress>("skinning", T, "frames");
  for (int64_t t0 = 0; t0 < T; t0 += chunk_frames) {
    const int64_t t1 = std::min(T, t0 + chunk_frames);
    FlameParams p;
    p.shape = shape.to(opts).reshape({1, -1});
    p.expression = exp.slice(0, t0, t1).to(opts).unsqueeze(0);
    p.jaw_pose = jaw.slice(0, t0, t1).to(opts).unsqueeze(0);
    if (neck.defined()) p.neck_pose = neck.slice(0, t0, t1).to(opts).unsqueeze(0);
    FlameOutput out = model.Forward(p);
    vertices.push_back(out.vertices[0].to(at::kCPU));
    joints.push_back(out.joints[0].to(at::kCPU));
    if (bar) bar->Advance(t1 - t0);
  }
  if (bar) bar->Finish();
  return {at::cat(vertices, 0), at::cat(joints, 0)};
}

at::Tensor SequenceVertices(const FlameModel& model, const FlameSequence& seq, bool zero_pose,
                            int64_t chunk_frames) {
  return SkinFrames(model, seq.exp, seq.jaw, zero_pose ? at::Tensor() : seq.neck, seq.shape,
                    chunk_frames, /*progress=*/true)
      .vertices.to(at::kFloat);
}

MeshFormat ParseMeshFormat(const std::string& name) {
  if (name == "npy") return MeshFormat::kNpy;
  if (name == "obj") return MeshFormat::kObj;
  if (name == "ply") return MeshFormat::kPly;
  if (name == "pc2") return MeshFormat::kPc2;
  ETHEAD_FAIL("unknown mesh format '", name, "' (expected npy, obj, ply or pc2)");
}

namespace {

void CheckMesh(const at::Tensor& vertices, const at::Tensor& faces, const std::string& path) {
  ETHEAD_CHECK(vertices.dim() == 2 && vertices.size(1) == 3, path,
               ": vertices must have shape (V, 3), got ", vertices.sizes());
  ETHEAD_CHECK(faces.dim() == 2 && faces.size(1) == 3, path, ": faces must have shape (F, 3), got ",
               faces.sizes());
}

}  // namespace

void WriteObj(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces) {
  CheckMesh(vertices, faces, path);
  at::Tensor v = vertices.to(at::kCPU, at::kFloat).contiguous();
  at::Tensor f = faces.to(at::kCPU, at::kLong).contiguous();
  std::string out;
  out.reserve(v.size(0) * 40 + f.size(0) * 24);
  char line[96];
  const float* pv = v.data_ptr<float>();
  for (int64_t i = 0; i < v.size(0); ++i) {
    std::snprintf(line, sizeof(line), "v %.7g %.7g %.7g\n", pv[3 * i], pv[3 * i + 1],
                  pv[3 * i + 2]);
    out += line;
  }
  const int64_t* pf = f.data_ptr<int64_t>();
  for (int64_t i = 0; i < f.size(0); ++i) {
    std::snprintf(line, sizeof(line), "f %lld %lld %lld\n", static_cast<long long>(pf[3 * i] + 1),
                  static_cast<long long>(pf[3 * i + 1] + 1),
                  static_cast<long long>(pf[3 * i + 2] + 1));
    out += line;
  }
  io::WriteFileAtomic(path, out);
}

void WritePly(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces) {
  CheckMesh(vertices, faces, path);
  at::Tensor v = vertices.to(at::kCPU, at::kFloat).contiguous();
  at::Tensor f = faces.to(at::kCPU, at::kInt).contiguous();
  std::string out =
      StrCat("ply\nformat binary_little_endian 1.0\ncomment written by ethead\n", "element vertex ",
             v.size(0), "\nproperty float x\nproperty float y\nproperty float z\n", "element face ",
             f.size(0), "\nproperty list uchar int vertex_indices\nend_header\n");
  out.append(reinterpret_cast<const char*>(v.data_ptr<float>()), v.numel() * sizeof(float));
  const int32_t* pf = f.data_ptr<int32_t>();
  for (int64_t i = 0; i < f.size(0); ++i) {
    out.push_back(3);
    out.append(reinterpret_cast<const char*>(pf + 3 * i), 3 * sizeof(int32_t));
  }
  io::WriteFileAtomic(path, out);
}

std::string Pc2Header(int64_t points, int64_t samples) {
  ETHEAD_CHECK(points > 0 && points <= INT32_MAX && samples >= 0 && samples <= INT32_MAX,
               "PC2: ", points, " points x ", samples, " samples do not fit its int32 header");
  static_assert(sizeof(float) == 4 && sizeof(int32_t) == 4, "PC2 needs 4-byte fields");
  static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "PC2 is little endian: a host order");
  std::string h("POINTCACHE2\0", 12);
  auto put = [&](const void* p) { h.append(static_cast<const char*>(p), 4); };  // little endian
  const int32_t version = 1, n = static_cast<int32_t>(points), k = static_cast<int32_t>(samples);
  const float start = 0.0f, rate = 1.0f;
  put(&version);
  put(&n);
  put(&start);
  put(&rate);
  put(&k);
  return h;
}

void ExportMeshes(const at::Tensor& vertices, const at::Tensor& faces, const std::string& path,
                  MeshFormat format) {
  ETHEAD_CHECK(vertices.dim() == 3 && vertices.size(2) == 3, path,
               ": vertices must have shape (T, V, 3), got ", vertices.sizes());
  if (format == MeshFormat::kNpy) {
    io::WriteNpy(path, vertices.to(at::kFloat));
    return;
  }
  if (format == MeshFormat::kPc2) {
    const at::Tensor v = vertices.to(at::kCPU, at::kFloat).contiguous();
    std::string out = Pc2Header(v.size(1), v.size(0));
    out.append(reinterpret_cast<const char*>(v.data_ptr<float>()), v.numel() * sizeof(float));
    io::WriteFileAtomic(path, out);
    return;
  }
  io::AtomicDirectory dir(path);
  const char* ext = format == MeshFormat::kObj ? "obj" : "ply";
  Progress progress("writing meshes", vertices.size(0), "files");
  for (int64_t t = 0; t < vertices.size(0); ++t) {
    char name[64];
    std::snprintf(name, sizeof(name), "frame_%06lld.%s", static_cast<long long>(t), ext);
    if (format == MeshFormat::kObj) {
      WriteObj(dir.Path(name), vertices[t], faces);
    } else {
      WritePly(dir.Path(name), vertices[t], faces);
    }
    progress.Advance();
  }
  progress.Finish();
  dir.Commit();
}

void ExportSequenceMeshes(const FlameModel& model, const FlameSequence& seq, bool zero_pose,
                          int64_t chunk_frames, const std::string& path, MeshFormat format) {
  ETHEAD_CHECK(chunk_frames > 0, "chunk_frames must be positive, got ", chunk_frames);
  const int64_t T = seq.frames();
  const at::Tensor neck = zero_pose ? at::Tensor() : seq.neck;
  const at::Tensor faces = model.faces();
  Progress progress("exporting meshes", T, "frames");
  // One chunk of frames skinned at a time: memory stays O(chunk), whatever T.
  auto for_each_chunk = [&](const std::function<void(int64_t t0, const at::Tensor& v)>& sink) {
    for (int64_t t0 = 0; t0 < T; t0 += chunk_frames) {
      const int64_t t1 = std::min(T, t0 + chunk_frames);
      const at::Tensor v =
          SkinFrames(model, seq.exp.slice(0, t0, t1), seq.jaw.slice(0, t0, t1),
                     neck.defined() ? neck.slice(0, t0, t1) : neck, seq.shape, chunk_frames)
              .vertices.to(at::kFloat)
              .contiguous();
      io::CheckFinite(
          v, path + ": vertices of frames " + std::to_string(t0) + ".." + std::to_string(t1 - 1));
      sink(t0, v);
      progress.Advance(t1 - t0);
    }
  };
  if (format == MeshFormat::kNpy || format == MeshFormat::kPc2) {
    // One file: a header, then the float32 vertices frame after frame.
    io::WriteAtomicWith(path, [&](const std::string& tmp) {
      std::unique_ptr<FILE, int (*)(FILE*)> f(std::fopen(tmp.c_str(), "wb"), &std::fclose);
      ETHEAD_CHECK(f, "cannot create '", tmp, "': ", std::strerror(errno));
      const std::string header = format == MeshFormat::kNpy
                                     ? io::NpyHeader(at::kFloat, {T, model.num_vertices(), 3})
                                     : Pc2Header(model.num_vertices(), T);
      bool ok = std::fwrite(header.data(), 1, header.size(), f.get()) == header.size();
      for_each_chunk([&](int64_t, const at::Tensor& v) {
        const size_t bytes = static_cast<size_t>(v.numel()) * sizeof(float);
        ok = ok && std::fwrite(v.data_ptr<float>(), 1, bytes, f.get()) == bytes;
        ETHEAD_CHECK(ok, "write to '", tmp, "' failed: ", std::strerror(errno));
      });
      ok = ok && std::fflush(f.get()) == 0;
      ETHEAD_CHECK(ok && std::fclose(f.release()) == 0, "write to '", tmp,
                   "' failed: ", std::strerror(errno));
    });
  } else {
    io::AtomicDirectory dir(path);
    const char* ext = format == MeshFormat::kObj ? "obj" : "ply";
    for_each_chunk([&](int64_t t0, const at::Tensor& v) {
      for (int64_t k = 0; k < v.size(0); ++k) {
        char name[64];
        std::snprintf(name, sizeof(name), "frame_%06lld.%s", static_cast<long long>(t0 + k), ext);
        if (format == MeshFormat::kObj) {
          WriteObj(dir.Path(name), v[k], faces);
        } else {
          WritePly(dir.Path(name), v[k], faces);
        }
      }
    });
    dir.Commit();
  }
  progress.Finish();
}

}  // namespace ethead::flame
