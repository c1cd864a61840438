#include "ethead/nn/blocks.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>

#include <cmath>
#include <utility>

#include "ethead/core/error.h"
#include "ethead/nn/linear.h"

namespace ethead::nn {

MlpImpl::MlpImpl(MlpOptions o) : options(std::move(o)) { reset(); }

void MlpImpl::reset() {
  ETHEAD_CHECK(options.activation() == "gelu" || options.activation() == "relu" ||
                   options.activation() == "silu",
               "mlp: activation must be gelu, relu or silu, got '", options.activation(), "'");
  fc1 = register_module("0", torch::nn::Linear(options.in(), options.hidden()));
  fc2 = register_module("2", torch::nn::Linear(options.hidden(), options.out()));
}

at::Tensor MlpImpl::forward(const at::Tensor& x) {
  at::Tensor h = Linear(fc1, x);
  if (options.activation() == "gelu") {
    h = at::gelu(h);
  } else if (options.activation() == "relu") {
    h = at::relu(h);
  } else {
    h = at::silu(h);
  }
  return Linear(fc2, h);
}

AdaLayerNormImpl::AdaLayerNormImpl(AdaLayerNormOptions o) : options(std::move(o)) { reset(); }

void AdaLayerNormImpl::reset() {
  proj = register_module("proj", torch::nn::Linear(options.cond_dim(), 2 * options.dim()));
  torch::nn::init::zeros_(proj->weight);
  torch::nn::init::zeros_(proj->bias);
}

at::Tensor AdaLayerNormImpl::forward(const at::Tensor& x, const at::Tensor& cond) {
  return Modulate(x, Modulation(cond));
}

std::pair<at::Tensor, at::Tensor> AdaLayerNormImpl::Modulation(const at::Tensor& cond) {
  const int64_t cond_dim = options.cond_dim();
  ETHEAD_CHECK((cond.dim() == 2 || cond.dim() == 3) && cond.size(-1) == cond_dim,
               "AdaLN: condition must be (B, ", cond_dim, ") or (B, T, ", cond_dim, "), got ",
               cond.sizes());
  at::Tensor c = cond.dim() == 2 ? cond.unsqueeze(1) : cond;  // (B, 1|T, C)
  auto gb = Linear(proj, c).chunk(2, -1);
  return {1 + gb[0], gb[1]};
}

at::Tensor AdaLayerNormImpl::Modulate(const at::Tensor& x,
                                      const std::pair<at::Tensor, at::Tensor>& m) const {
  const int64_t dim = options.dim();
  ETHEAD_CHECK(x.dim() == 3 && x.size(-1) == dim, "AdaLN: x must be (B, T, ", dim, "), got ",
               x.sizes());
  return at::layer_norm(x, {dim}, {}, {}, options.eps()) * m.first + m.second;
}

at::Tensor SinusoidalTable(int64_t max_len, int64_t dim) {
  ETHEAD_CHECK(dim > 0 && dim % 2 == 0, "sinusoidal table: dim must be even, got ", dim);
  // In double: the arguments reach max_len radians, where float32 loses 1e-5.
  at::Tensor pos = at::arange(max_len, at::kDouble).unsqueeze(1);
  at::Tensor div = at::exp(at::arange(0, dim, 2, at::kDouble) * (-std::log(10000.0) / dim));
  at::Tensor pe = at::zeros({max_len, dim}, at::kDouble);
  pe.slice(1, 0, dim, 2).copy_(at::sin(pos * div));
  pe.slice(1, 1, dim, 2).copy_(at::cos(pos * div));
  return pe.to(at::kFloat);
}

TimestepEmbeddingImpl::TimestepEmbeddingImpl(TimestepEmbeddingOptions o) : options(std::move(o)) {
  reset();
}

void TimestepEmbeddingImpl::reset() {
  const int64_t dim = options.dim();
  pe = register_buffer("pe", SinusoidalTable(options.num_timesteps() + 1, dim));
  map = register_module("map", Mlp(MlpOptions(dim, dim, dim)));
}

at::Tensor TimestepEmbeddingImpl::forward(const at::Tensor& steps) {
  return map(pe.index_select(0, steps.to(at::kLong).reshape({-1})));
}

at::Tensor AlignmentMask(int64_t frames, const at::TensorOptions& options) {
  return at::eye(frames, options.dtype(at::kBool)).logical_not();
}

}  // namespace ethead::nn
