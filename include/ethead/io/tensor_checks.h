// Checks applied where tensors enter or leave the program: a NaN or an
// infinity in a loaded weight, an input array or a generated output is an
// error naming it, never something passed on or reported as a result.
#ifndef ETHEAD_IO_TENSOR_CHECKS_H_
#define ETHEAD_IO_TENSOR_CHECKS_H_

#include <ATen/core/Tensor.h>
#include <c10/core/ScalarType.h>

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

// The values of an unsigned array read as the signed type of its size (`raw`:
// int16, int32 or int64 holding the bit patterns of a `bytes`-byte unsigned
// type), in a type that holds them, since LibTorch 1.13 has none above uint8:
// uint16 -> int32 and uint32 -> int64 (widened, the sign extension masked
// off), uint64 -> int64 where every value is below 2^63; else an error
// "<where>: <kind> value V exceeds the int64 maximum ...". The .npy and
// safetensors readers share it.
at::Tensor WidenUnsigned(const at::Tensor& raw, int bytes, const std::string& where,
                         const std::string& kind);

}  // namespace ethead::io

#endif  // ETHEAD_IO_TENSOR_CHECKS_H_
