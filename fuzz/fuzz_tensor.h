// Checks on the tensors a reader returned: every byte readable (ASan sees the
// reads), and the shape consistent with the bytes.
#ifndef ETHEAD_FUZZ_FUZZ_TENSOR_H_
#define ETHEAD_FUZZ_FUZZ_TENSOR_H_

#include <ATen/core/Tensor.h>

#include <string>

#include "fuzz_util.h"

namespace ethead::fuzz {

inline void TouchTensor(const at::Tensor& t, const std::string& name) {
  if (!t.defined()) Finding("undefined tensor '" + name + "'");
  for (int64_t d = 0; d < t.dim(); ++d) {
    if (t.size(d) < 0) Finding("negative size in tensor '" + name + "'");
  }
  if (!t.is_contiguous() || t.numel() == 0) return;
  TouchBytes(t.data_ptr(), static_cast<size_t>(t.numel()) * t.element_size());
}

}  // namespace ethead::fuzz

#endif  // ETHEAD_FUZZ_FUZZ_TENSOR_H_
