// numpy's .npy and .npz formats, interchangeable with numpy.save / savez /
// savez_compressed / load. Supported dtypes: float16/32/64, int8/16/32/64,
// uint8/16/32/64 and bool, little- or big-endian, C or Fortran order on
// reading (uint16 is read as int32, uint32 and uint64 as int64, a uint64
// above 2^63 - 1 an error); writing is little-endian C order. .npz members
// may be stored or deflated; their CRC-32 is checked.
#ifndef ETHEAD_IO_NPY_H_
#define ETHEAD_IO_NPY_H_

#include <ATen/core/Tensor.h>

#include <map>
#include <string>

namespace ethead::io {

// Named arrays, as in an .npz archive (keys without the ".npy" suffix).
using TensorMap = std::map<std::string, at::Tensor>;

// Decodes one .npy image. `origin` names the source in errors.
at::Tensor DecodeNpy(const std::string& bytes, const std::string& origin);
// Encodes a tensor (any device, any layout) as .npy version 1.0 (2.0 when the
// header needs it).
std::string EncodeNpy(const at::Tensor& tensor);

at::Tensor ReadNpy(const std::string& path);
void WriteNpy(const std::string& path, const at::Tensor& tensor);  // atomic

TensorMap ReadNpz(const std::string& path);
// Writes atomically; `compress` chooses deflated (savez_compressed) or stored
// (savez) members. Members carry a fixed time stamp (1980-01-01), so equal
// arrays give byte-identical files.
void WriteNpz(const std::string& path, const TensorMap& arrays, bool compress = true);

// Reads member `name` of an .npz, throwing naming the file and member when it
// is absent; `expected_dims` >= 0 also checks the rank.
at::Tensor NpzGet(const TensorMap& arrays, const std::string& name, const std::string& path,
                  int64_t expected_dims = -1);

}  // namespace ethead::io

#endif  // ETHEAD_IO_NPY_H_
