// FLAME parameter sequences on disk (docs/design.md: <clip>.npz with exp [T,50],
// jaw [T,3], neck [T,3] axis-angle radians, shape [100], fps) and what is
// made from them: the mesh of every frame, and its export as one .npy or a
// folder of .obj / .ply files.
#ifndef ETHEAD_FLAME_SEQUENCE_H_
#define ETHEAD_FLAME_SEQUENCE_H_

#include <ATen/core/Tensor.h>

#include <string>

#include "ethead/core/rates.h"
#include "ethead/flame/flame_model.h"

namespace ethead::flame {

struct FlameSequence {
  at::Tensor exp;    // (T, 50) float32
  at::Tensor jaw;    // (T, 3) axis-angle
  at::Tensor neck;   // (T, 3) axis-angle: the head rotation
  at::Tensor shape;  // (100,)
  double fps = kMotionFps;
  int64_t frames() const { return exp.defined() ? exp.size(0) : 0; }
};

// Reads and validates a sequence file; errors name the file and the member
// (missing, wrong shape, non-finite values, fps <= 0). `shape` may be stored
// as [100] or [1,100]; `vertices`, if present, is ignored.
FlameSequence ReadFlameSequence(const std::string& path);
// Writes `seq` (float32 arrays, fps float64) atomically; with `vertices`
// (T, V, 3) also a float32 `vertices` member.
void WriteFlameSequence(const std::string& path, const FlameSequence& seq,
                        const at::Tensor& vertices = {});

// Skinning of T frames in chunks of `chunk_frames` on the model's device,
// under InferenceMode: exp (T, E), jaw (T, 3), neck (T, 3) or undefined for
// zero head pose, shape (S,). Returns vertices (T, V, 3) and joints (T, 5, 3)
// on the CPU in the model's dtype. `progress` shows a progress bar.
struct SkinnedFrames {
  at::Tensor vertices;
  at::Tensor joints;
};
SkinnedFrames SkinFrames(const FlameModel& model, const at::Tensor& exp, const at::Tensor& jaw,
                         const at::Tensor& neck, const at::Tensor& shape, int64_t chunk_frames = 64,
                         bool progress = false);

// Meshes of every frame, (T, V, 3) float32 on the CPU, computed under
// InferenceMode in chunks of `chunk_frames` on the model's device. With
// `zero_pose` the head rotation (neck) is zeroed, as the vertex metrics want;
// the jaw is kept.
at::Tensor SequenceVertices(const FlameModel& model, const FlameSequence& seq, bool zero_pose,
                            int64_t chunk_frames = 64);

// kPc2: a point cache (the PC2 format Blender's Mesh Cache modifier, 3ds Max
// and Maya read): one file, every frame's vertex positions, no faces; the
// topology is FLAME's, as in any frame's .obj (same vertex order).
enum class MeshFormat { kNpy, kObj, kPly, kPc2 };

// "npy" / "obj" / "ply" / "pc2"; throws naming the bad value.
MeshFormat ParseMeshFormat(const std::string& name);

// One mesh: vertices (V, 3), faces (F, 3) zero-based. OBJ is text with
// one-based faces; PLY is binary little-endian (float vertices, int32 faces).
void WriteObj(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces);
void WritePly(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces);

// The PC2 header of a cache of `samples` frames of `points` vertices (32
// bytes: "POINTCACHE2\0", int32 version 1, int32 points, float32 start frame
// 0, float32 sample rate 1 = one sample a frame, int32 samples; little
// endian); float32 x, y, z per vertex per frame follow it.
std::string Pc2Header(int64_t points, int64_t samples);

// vertices (T, V, 3). kNpy writes `path` as one float32 array, kPc2 as one
// point cache; kObj / kPly write <path>/frame_000000.<ext> ... into a folder
// that appears complete or not at all.
void ExportMeshes(const at::Tensor& vertices, const at::Tensor& faces, const std::string& path,
                  MeshFormat format);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_SEQUENCE_H_
