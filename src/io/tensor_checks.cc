#include "ethead/io/tensor_checks.h"

#include <ATen/ATen.h>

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

}  // namespace ethead::io
