// y = x Wᵀ + b of a torch::nn::Linear through at::linear.
//
// The module's own forward (the C++ frontend's F::linear) computes a product
// followed by `output += bias` for inputs of more than two dimensions. Under
// bf16 autocast that is a bf16 product plus a separate, broadcast, mixed-dtype
// add of the fp32 bias, a slow element-wise kernel per layer (in a MASE step
// more GPU time than the attention; docs/mase-training.md). at::linear, what
// Python's nn.Linear calls, casts the bias with the other operands and folds it
// into the matrix product (cuBLASLt's epilogue on CUDA, addmm on the CPU).
#ifndef ETHEAD_NN_LINEAR_H_
#define ETHEAD_NN_LINEAR_H_

#include <ATen/ATen.h>
#include <torch/nn/modules/linear.h>

namespace ethead::nn {

// x (..., in) -> (..., out).
inline at::Tensor Linear(const torch::nn::Linear& layer, const at::Tensor& x) {
  return at::linear(x, layer->weight, layer->bias);
}

}  // namespace ethead::nn

#endif  // ETHEAD_NN_LINEAR_H_
