// safetensors (https://github.com/huggingface/safetensors) reading and writing.
// Layout: 8-byte little-endian header length N, N bytes of JSON mapping each
// tensor name to {dtype, shape, data_offsets: [begin, end)} relative to the
// data block (plus an optional "__metadata__" of strings), then the data.
// Reading memory-maps the file and returns tensors that alias the mapping
// (copy-on-write: writing to them never touches the file) when the data is
// aligned for its dtype; misaligned tensors are copied.
#ifndef ETHEAD_IO_SAFETENSORS_H_
#define ETHEAD_IO_SAFETENSORS_H_

#include <ATen/core/Tensor.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "ethead/io/npy.h"  // TensorMap

namespace ethead::io {

// The version of the files ethead writes. Every safetensors file it writes
// (checkpoints' model and optimizer, exported encoders, converted weights
// written here) carries it as __metadata__ "ethead.format_version"; reading a
// file of a newer version is refused with a message that says so. Files
// without it (older ethead, weights from elsewhere) are read. Raise it when
// a file ethead writes changes in a way an older reader would misread.
inline constexpr int kFormatVersion = 1;
inline constexpr const char* kFormatVersionKey = "ethead.format_version";

struct SafeTensorInfo {
  std::string dtype;            // "F32", "BF16", ...
  std::vector<int64_t> shape;   // row-major
  uint64_t begin = 0, end = 0;  // byte offsets in the data block
};

class SafeTensorsFile {
 public:
  // Opens and validates `path`: header length within the file, valid JSON,
  // known dtypes, offsets in range, sizes = numel x element size, no overlap.
  explicit SafeTensorsFile(const std::string& path);

  const std::string& path() const { return path_; }
  std::vector<std::string> names() const;  // sorted
  bool contains(const std::string& name) const { return infos_.count(name) > 0; }
  const SafeTensorInfo& info(const std::string& name) const;
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

  // The tensor `name` on the CPU; throws naming the file if absent.
  at::Tensor Get(const std::string& name) const;
  TensorMap GetAll() const;

 private:
  struct Mapping;
  std::string path_;
  std::shared_ptr<Mapping> map_;
  std::map<std::string, SafeTensorInfo> infos_;
  std::map<std::string, std::string> metadata_;
  uint64_t data_start_ = 0;
};

// Loads every tensor of a file (views of the mapping where possible).
TensorMap LoadSafeTensors(const std::string& path);

// Writes tensors (any device; made contiguous on the CPU) and string metadata,
// atomically. Names are written in sorted order, the header padded with
// spaces to a multiple of 8 bytes as the reference writer does.
void SaveSafeTensors(const std::string& path, const TensorMap& tensors,
                     const std::map<std::string, std::string>& metadata = {});

// "F32" <-> at::kFloat, etc.
at::ScalarType SafeTensorsDtype(const std::string& name);
std::string SafeTensorsDtypeName(at::ScalarType type);

}  // namespace ethead::io

#endif  // ETHEAD_IO_SAFETENSORS_H_
