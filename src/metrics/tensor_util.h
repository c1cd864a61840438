// Private helpers of the metrics component: turning the caller's tensors into
// float64 CPU buffers with shape checks whose errors name the argument.
#ifndef ETHEAD_SRC_METRICS_TENSOR_UTIL_H_
#define ETHEAD_SRC_METRICS_TENSOR_UTIL_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

namespace ethead::metrics::detail {

// Contiguous float64 CPU copy of `t` (a no-op when it already is one). Throws
// naming `what` when `t` is undefined or not floating point.
at::Tensor ToCpuDouble(const at::Tensor& t, const std::string& what);

// Checks t.dim() == dims and, for each i with shape[i] >= 0, t.size(i) == shape[i].
void CheckShape(const at::Tensor& t, const std::vector<int64_t>& shape, const std::string& what);

// Vertex ids of a region tensor (K) as int64, each checked to lie in [0, num_vertices).
std::vector<int64_t> RegionIndices(const at::Tensor& region, int64_t num_vertices,
                                   const std::string& what);

// Shape as "(2, 3, 4)" for messages.
std::string ShapeString(const at::Tensor& t);

}  // namespace ethead::metrics::detail

#endif  // ETHEAD_SRC_METRICS_TENSOR_UTIL_H_
