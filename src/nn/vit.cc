#include "ethead/nn/vit.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>

#include <cmath>

#include "ethead/core/error.h"
#include "ethead/nn/attention.h"
#include "ethead/nn/linear.h"

namespace ethead::nn {
namespace {

// MAE's and timm's initialisation of a Linear: xavier-uniform weight, zero bias.
torch::nn::Linear XavierLinear(int64_t in, int64_t out, bool bias) {
  torch::nn::Linear l(torch::nn::LinearOptions(in, out).bias(bias));
  torch::nn::init::xavier_uniform_(l->weight);
  if (bias) torch::nn::init::zeros_(l->bias);
  return l;
}

}  // namespace

VitAttentionImpl::VitAttentionImpl(VitBlockOptions o) : options(std::move(o)) { reset(); }

void VitAttentionImpl::reset() {
  const int64_t d = options.dim(), h = options.num_heads();
  ETHEAD_CHECK(d > 0 && h > 0 && d % h == 0, "vit: dim ", d, " must be a positive multiple of ",
               "num_heads ", h);
  qkv = register_module("qkv", XavierLinear(d, 3 * d, options.qkv_bias()));
  proj = register_module("proj", XavierLinear(d, d, true));
}

at::Tensor VitAttentionImpl::forward(const at::Tensor& x, const at::Tensor& key_padding_mask) {
  const int64_t d = options.dim(), h = options.num_heads();
  ETHEAD_CHECK(x.dim() == 3 && x.size(2) == d, "vit attention: input must be (B, L, ", d, "), got ",
               x.sizes());
  const int64_t b = x.size(0), l = x.size(1);
  // (B, L, 3, H, D) -> (3, B, H, L, D), timm's layout of the fused projection.
  at::Tensor qkv_ = Linear(qkv, x).view({b, l, 3, h, d / h}).permute({2, 0, 3, 1, 4});
  at::Tensor out = ScaledDotProductAttention(qkv_[0], qkv_[1], qkv_[2],
                                             MergeMasks(at::Tensor(), key_padding_mask),
                                             options.attn_dropout(), is_training());
  return Linear(proj, out.transpose(1, 2).reshape({b, l, d}));
}

VitMlpImpl::VitMlpImpl(int64_t dim_, int64_t hidden_) : dim(dim_), hidden(hidden_) { reset(); }

void VitMlpImpl::reset() {
  ETHEAD_CHECK(dim > 0 && hidden > 0, "vit mlp: dim ", dim, " and hidden ", hidden,
               " must be positive");
  fc1 = register_module("fc1", XavierLinear(dim, hidden, true));
  fc2 = register_module("fc2", XavierLinear(hidden, dim, true));
}

at::Tensor VitMlpImpl::forward(const at::Tensor& x) {
  return Linear(fc2, at::gelu(Linear(fc1, x)));
}

VitBlockImpl::VitBlockImpl(VitBlockOptions o) : options(std::move(o)) { reset(); }

void VitBlockImpl::reset() {
  const int64_t d = options.dim();
  const auto hidden = static_cast<int64_t>(std::llround(options.mlp_ratio() * double(d)));
  auto ln = torch::nn::LayerNormOptions({d}).eps(options.layer_norm_eps());
  norm1 = register_module("norm1", torch::nn::LayerNorm(ln));
  attn = register_module("attn", VitAttention(options));
  norm2 = register_module("norm2", torch::nn::LayerNorm(ln));
  mlp = register_module("mlp", VitMlp(d, hidden));
}

at::Tensor VitBlockImpl::forward(const at::Tensor& x, const at::Tensor& key_padding_mask) {
  at::Tensor y = x + attn(norm1(x), key_padding_mask);
  return y + mlp(norm2(y));
}

}  // namespace ethead::nn
