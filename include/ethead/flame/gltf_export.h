// glTF 2.0 export of a FLAME sequence (docs/gltf.md): the subject's mesh with
// its shape applied, the expression basis and the pose correctives as morph
// targets, a skin on FLAME's five joints and the sequence as one animation,
// so that Blender, three.js, Unity and Unreal play it as it is.
//
// What the file holds (T frames, V vertices, F faces, J = 5 joints):
//   mesh      POSITION = v_template + shapedirs[..., :100] . shape (metres),
//             NORMAL (area-weighted, of that mesh), JOINTS_0 / WEIGHTS_0 (the
//             four largest skinning weights, renormalised), indices (F*3 uint32)
//   targets   172 POSITION morph targets: each of the 86 basis directions D
//             (the 50 expression directions, then the 36 pose correctives
//             posedirs[..., k], k = 9 (j-1) + 3 r + c for joint j = 1..4,
//             entry (r, c) of R_j - I) as <name>_pos = +s D and <name>_neg =
//             -s D, s the largest |coefficient| D has in the sequence
//             (extras.morph_target_scales), so that every weight is in [0, 1]
//   skin      nodes root, neck, jaw, left_eye, right_eye; inverse bind
//             matrices translate by -J_j, J = J_regressor . (shaped mesh)
//   animation one clip at the sequence's fps, LINEAR: morph weights per frame
//             (of each coefficient c, the 50 expression coefficients and the
//             36 values of R_j - I: max(c, 0) / s and max(-c, 0) / s, so the
//             pose correctives are exact at every frame), joint
//             rotations (quaternions of the axis-angle poses) and joint
//             translations (FLAME regresses its joints from the mesh with the
//             expression applied, so they move with the expression; the
//             translations carry that, keeping the skinning exact).
// Frame k of the animation, evaluated as the glTF 2.0 specification says
// (morph targets, then skinning with world(j) . inverseBind(j)), equals
// FlameModel::Forward on the same parameters up to float32 rounding.
#ifndef ETHEAD_FLAME_GLTF_EXPORT_H_
#define ETHEAD_FLAME_GLTF_EXPORT_H_

#include <cstdint>
#include <string>

#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"

namespace ethead::flame {

enum class GltfFormat { kGltf, kGlb };

// "gltf" / "glb"; throws naming the bad value.
GltfFormat ParseGltfFormat(const std::string& name);

// The basis directions: the expression basis, then the pose correctives; the
// file holds each twice (signed halves), so every weight lies in [0, 1].
inline constexpr int64_t kGltfBasisTargets = kNumExpression + kNumPoseFeatures;  // 86
inline constexpr int64_t kGltfMorphTargets = 2 * kGltfBasisTargets;              // 172

// The most frames one glTF file holds: the animation data (828 bytes a frame,
// and 344 a frame while it is built) sits in memory beside the 10.9 MB mesh
// and the file's bytes, so memory stays below 800 MB.
inline constexpr int64_t kMaxGltfFrames = 4 * 3600 * 25;

struct GltfStats {
  // Largest skinning weight a vertex lost to the four-influence limit (0 when
  // no vertex has more than four non-zero weights; FLAME and the synthetic
  // model have at most four).
  double dropped_weight = 0;
  int64_t vertices_over_four = 0;  // vertices with more than four non-zero weights
  int64_t bytes = 0;               // size of the file
};

// The file's bytes: a .glb (binary container: JSON chunk and BIN chunk, each
// 4-byte aligned) or a .gltf (JSON with the buffer as a base64 data URI, one
// self-contained file). seq.exp (T, 50), jaw (T, 3), neck (T, 3), shape (100,),
// 1 <= T <= kMaxGltfFrames, all finite (throws naming `origin` otherwise).
// With `zero_pose` the neck rotation is zero, as in ExportSequenceMeshes.
std::string GltfBytes(const FlameModel& model, const FlameSequence& seq, GltfFormat format,
                      bool zero_pose, const std::string& origin, GltfStats* stats = nullptr);

// GltfBytes written to `path` atomically.
GltfStats WriteGltf(const std::string& path, const FlameModel& model, const FlameSequence& seq,
                    GltfFormat format, bool zero_pose);

// Throws naming `origin` unless `bytes` is a well-formed GLB container: the
// magic "glTF", version 2, the header length equal to the size, a JSON chunk
// first whose text parses as JSON with asset.version "2.0", and chunks that
// fit the file.
void CheckGlb(const std::string& bytes, const std::string& origin);

// RFC 4648 base64 (with padding): how a .gltf embeds its buffer and how
// `ethead view` embeds the .glb and the audio in its page.
std::string Base64Encode(const std::string& bytes);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_GLTF_EXPORT_H_
