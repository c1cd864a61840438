// Checks applied where tensors enter or leave the program: a NaN or an
// infinity in a loaded weight, an input array or a generated output is an
// error naming it, never something passed on or reported as a result.
#ifndef ETHEAD_IO_TENSOR_CHECKS_H_
#define ETHEAD_IO_TENSOR_CHECKS_H_

#include <ATen/core/Tensor.h>

#include <map>
#include <string>

namespace ethead::io {

// Throws "<what> holds N NaN or infinite value(s) of M" unless every element
// of a floating-point `t` (any shape, any device) is finite; integer and
// undefined tensors pass. One host synchronisation: call it at load and
// output time, not per step.
void CheckFinite(const at::Tensor& t, const std::string& what);

// CheckFinite on every tensor, each named "<origin>: tensor '<name>'".
void CheckAllFinite(const std::map<std::string, at::Tensor>& tensors, const std::string& origin);

}  // namespace ethead::io

#endif  // ETHEAD_IO_TENSOR_CHECKS_H_
