#include "tensor_util.h"

#include "ethead/core/error.h"

namespace ethead::metrics::detail {

std::string ShapeString(const at::Tensor& t) {
  std::string s = "(";
  for (int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
  return s + ")";
}

at::Tensor ToCpuDouble(const at::Tensor& t, const std::string& what) {
  ETHEAD_CHECK(t.defined(), what, ": tensor is missing");
  ETHEAD_CHECK(t.is_floating_point(), what, ": expected a floating-point tensor, got ",
               t.scalar_type());
  return t.to(at::kCPU, at::kDouble).contiguous();
}

void CheckShape(const at::Tensor& t, const std::vector<int64_t>& shape, const std::string& what) {
  bool ok = t.dim() == static_cast<int64_t>(shape.size());
  for (size_t i = 0; ok && i < shape.size(); ++i) {
    if (shape[i] >= 0 && t.size(static_cast<int64_t>(i)) != shape[i]) ok = false;
  }
  if (ok) return;
  std::string want = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    want += (i ? ", " : "") + (shape[i] >= 0 ? std::to_string(shape[i]) : std::string("*"));
  }
  ETHEAD_FAIL(what, ": expected shape ", want, "), got ", ShapeString(t));
}

std::vector<int64_t> RegionIndices(const at::Tensor& region, int64_t num_vertices,
                                   const std::string& what) {
  ETHEAD_CHECK(region.defined(), what, ": region is missing");
  ETHEAD_CHECK(region.dim() == 1, what, ": expected a 1-D index tensor (K), got shape ",
               ShapeString(region));
  ETHEAD_CHECK(
      !region.is_floating_point() && !region.is_complex() && region.scalar_type() != at::kBool,
      what, ": expected integer vertex indices, got ", region.scalar_type());
  ETHEAD_CHECK(region.numel() > 0, what, ": region is empty");
  const at::Tensor r = region.to(at::kCPU, at::kLong).contiguous();
  const int64_t* p = r.data_ptr<int64_t>();
  std::vector<int64_t> out(p, p + r.numel());
  for (int64_t v : out) {
    ETHEAD_CHECK(v >= 0 && v < num_vertices, what, ": vertex index ", v, " outside [0, ",
                 num_vertices, ")");
  }
  return out;
}

}  // namespace ethead::metrics::detail
