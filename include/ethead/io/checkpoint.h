// Checkpoint folders (DESIGN.md, "File formats"):
//   <dir>/model.safetensors   parameters and buffers, reference key names
//   <dir>/optimizer.safetensors  optimiser state (absent for inference-only)
//   <dir>/config.json         the resolved configuration that built the model
//   <dir>/state.json          step, RNG state, data position: whatever resumes
// The folder is written under a temporary name and renamed into place, so a
// killed writer never leaves a half-written checkpoint.
#ifndef ETHEAD_IO_CHECKPOINT_H_
#define ETHEAD_IO_CHECKPOINT_H_

#include <string>

#include "ethead/core/config.h"
#include "ethead/io/npy.h"

namespace ethead::io {

struct Checkpoint {
  TensorMap model;
  TensorMap optimizer;  // may be empty
  Json config = Json::object();
  Json state = Json::object();
};

// Writes `ckpt` to `dir` atomically (replacing an existing folder).
void SaveCheckpoint(const std::string& dir, const Checkpoint& ckpt);

// Reads a checkpoint folder; errors name the folder and the missing or bad file.
Checkpoint LoadCheckpoint(const std::string& dir, bool with_optimizer = true);

}  // namespace ethead::io

#endif  // ETHEAD_IO_CHECKPOINT_H_
