// Meshes of a whole FLAME sequence written without holding them all: the
// streaming path behind `ethead export`, and the bound on declared lengths.
#ifndef ETHEAD_FLAME_MESH_EXPORT_H_
#define ETHEAD_FLAME_MESH_EXPORT_H_

#include <cstdint>
#include <string>

#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"

namespace ethead::flame {

// The most frames a sequence file may declare: 4 hours at 25 fps.
// ReadFlameSequence refuses more (a small deflated file can declare millions).
inline constexpr int64_t kMaxSequenceFrames = 4 * 3600 * 25;

// The meshes of every frame of `seq` written as ExportMeshes does (one
// float32 .npy [T, V, 3], or a folder of .obj / .ply), skinned and written
// `chunk_frames` at a time, so memory does not grow with T. Vertices are
// checked finite before they are written.
void ExportSequenceMeshes(const FlameModel& model, const FlameSequence& seq, bool zero_pose,
                          int64_t chunk_frames, const std::string& path, MeshFormat format);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_MESH_EXPORT_H_
