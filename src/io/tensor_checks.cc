#include "ethead/io/tensor_checks.h"

#include <ATen/ATen.h>

#include <cstdint>
#include <limits>

#include "ethead/core/error.h"

namespace ethead::io {

void CheckFinite(const at::Tensor& t, const std::string& what) {
  if (!t.defined() || !at::isFloatingType(t.scalar_type()) || t.numel() == 0) return;
  const int64_t bad = (~at::isfinite(t)).sum().item<int64_t>();
  ETHEAD_CHECK(bad == 0, what, " holds ", bad, " NaN or infinite value(s) of ", t.numel());
}

void CheckAllFinite(const std::map<std::string, at::Tensor>& tensors, const std::string& origin) {
  for (const auto& [name, t] : tensors) CheckFinite(t, origin + ": tensor '" + name + "'");
}

at::Tensor WidenUnsigned(const at::Tensor& raw, int bytes, const std::string& where,
                         const std::string& kind) {
  if (bytes < 8) {
    const at::ScalarType wider = bytes <= 2 ? at::kInt : at::kLong;
    // Widen, then mask off the sign extension: int16 -1 -> 65535.
    return raw.to(wider).bitwise_and((int64_t{1} << (8 * bytes)) - 1);
  }
  // uint64 bit patterns at or past 2^63 read as negative int64.
  const at::Tensor over = raw.lt(0);
  if (over.any().item<bool>()) {
    const uint64_t v = static_cast<uint64_t>(raw.masked_select(over)[0].item<int64_t>());
    ETHEAD_FAIL(where, ": ", kind, " value ", v, " exceeds the int64 maximum ",
                std::numeric_limits<int64_t>::max(), "; ", kind, " values are read as int64");
  }
  return raw;
}

}  // namespace ethead::io
