// The .npy header on its own, for writers that stream an array's data after
// it instead of holding the whole array (`ethead export`).
#ifndef ETHEAD_IO_NPY_HEADER_H_
#define ETHEAD_IO_NPY_HEADER_H_

#include <c10/core/ScalarType.h>
#include <c10/util/ArrayRef.h>

#include <cstdint>
#include <string>

namespace ethead::io {

// The bytes EncodeNpy puts before the C-order data of an array of `dtype`
// and `sizes` (magic, version 1.0 or 2.0, the dict, padding to 64 bytes).
std::string NpyHeader(c10::ScalarType dtype, c10::IntArrayRef sizes);

}  // namespace ethead::io

#endif  // ETHEAD_IO_NPY_HEADER_H_
