// Checkpoint folders (docs/design.md, "File formats"):
//   <dir>/model.safetensors   parameters and buffers, reference key names
//   <dir>/optimizer.safetensors  optimiser state (absent for inference-only)
//   <dir>/config.json         the resolved configuration that built the model
//   <dir>/state.json          step, RNG state, data position: whatever resumes
// The folder is written under a temporary name and renamed into place, so a
// killed writer never leaves a half-written checkpoint.
#ifndef ETHEAD_IO_CHECKPOINT_H_
#define ETHEAD_IO_CHECKPOINT_H_

#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/io/npy.h"

namespace ethead::io {

struct Checkpoint {
  TensorMap model;
  TensorMap optimizer;  // may be empty
  Json config = Json::object();
  Json state = Json::object();
  Json provenance;  // provenance.json (train/provenance.h) when not null
};

// Writes `ckpt` to `dir` atomically (replacing an existing folder).
void SaveCheckpoint(const std::string& dir, const Checkpoint& ckpt);

// Reads a checkpoint folder; errors name the folder and the missing or bad file.
Checkpoint LoadCheckpoint(const std::string& dir, bool with_optimizer = true);

// A run folder keeps its checkpoints as <run>/checkpoints/step_<N> (N zero-
// padded to 8 digits); training writes them, inference resolves them.
std::string CheckpointDirName(int64_t step);  // "step_00001000"
// The complete checkpoint folders of `run` (with model.safetensors), oldest first.
std::vector<std::pair<int64_t, std::string>> ListCheckpoints(const std::string& run);
// The newest checkpoint of a run folder, or `path` itself when it is a
// checkpoint folder. Throws naming `path` when there is none.
std::string ResolveCheckpoint(const std::string& path);

}  // namespace ethead::io

#endif  // ETHEAD_IO_CHECKPOINT_H_
