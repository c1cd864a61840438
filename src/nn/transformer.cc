#include "ethead/nn/transformer.h"

#include <ATen/ATen.h>

#include "ethead/core/error.h"

namespace ethead::nn {

TransformerDecoderLayerImpl::TransformerDecoderLayerImpl(TransformerDecoderLayerOptions o,
                                                         bool aligned)
    : options(std::move(o)), aligned_memory(aligned) {
  reset();
}

void TransformerDecoderLayerImpl::reset() {
  const int64_t e = options.d_model();
  ETHEAD_CHECK(options.activation() == "gelu" || options.activation() == "relu",
               "transformer: activation must be gelu or relu, got '", options.activation(), "'");
  auto attn = MultiheadAttentionOptions(e, options.nhead()).dropout(options.dropout());
  self_attn = register_module("self_attn", MultiheadAttention(attn));
  multihead_attn = register_module("multihead_attn", MultiheadAttention(attn));
  linear1 = register_module("linear1", torch::nn::Linear(e, options.dim_feedforward()));
  linear2 = register_module("linear2", torch::nn::Linear(options.dim_feedforward(), e));
  auto ln = torch::nn::LayerNormOptions({e}).eps(options.layer_norm_eps());
  norm1 = register_module("norm1", torch::nn::LayerNorm(ln));
  norm2 = register_module("norm2", torch::nn::LayerNorm(ln));
  norm3 = register_module("norm3", torch::nn::LayerNorm(ln));
  dropout = register_module("dropout", torch::nn::Dropout(options.dropout()));
  dropout1 = register_module("dropout1", torch::nn::Dropout(options.dropout()));
  dropout2 = register_module("dropout2", torch::nn::Dropout(options.dropout()));
  dropout3 = register_module("dropout3", torch::nn::Dropout(options.dropout()));
}

at::Tensor TransformerDecoderLayerImpl::FeedForward(const at::Tensor& x) {
  at::Tensor h = linear1(x);
  h = options.activation() == "gelu" ? at::gelu(h) : at::relu(h);
  return dropout3(linear2(dropout(h)));
}

at::Tensor TransformerDecoderLayerImpl::CrossAttention(const at::Tensor& x,
                                                       const at::Tensor& memory,
                                                       const at::Tensor& memory_mask,
                                                       const at::Tensor& memory_key_padding_mask) {
  if (!aligned_memory)
    return multihead_attn(x, memory, memory, memory_mask, memory_key_padding_mask);
  ETHEAD_CHECK(!memory_mask.defined() && !memory_key_padding_mask.defined(),
               "transformer: an aligned-memory decoder takes no memory masks");
  ETHEAD_CHECK(memory.size(1) == x.size(1), "transformer: aligned memory of ", memory.size(1),
               " frames for ", x.size(1), " target frames");
  return multihead_attn->ForwardAligned(memory);
}

at::Tensor TransformerDecoderLayerImpl::forward(const at::Tensor& tgt, const at::Tensor& memory,
                                                const at::Tensor& tgt_mask,
                                                const at::Tensor& memory_mask,
                                                const at::Tensor& tgt_key_padding_mask,
                                                const at::Tensor& memory_key_padding_mask) {
  at::Tensor x = tgt;
  if (options.norm_first()) {
    at::Tensor n = norm1(x);
    x = x + dropout1(self_attn(n, n, n, tgt_mask, tgt_key_padding_mask));
    x = x + dropout2(CrossAttention(norm2(x), memory, memory_mask, memory_key_padding_mask));
    return x + FeedForward(norm3(x));
  }
  x = norm1(x + dropout1(self_attn(x, x, x, tgt_mask, tgt_key_padding_mask)));
  x = norm2(x + dropout2(CrossAttention(x, memory, memory_mask, memory_key_padding_mask)));
  return norm3(x + FeedForward(x));
}

TransformerDecoderImpl::TransformerDecoderImpl(TransformerDecoderLayerOptions layer, int64_t n,
                                               bool final_norm_, bool aligned)
    : layer_options(std::move(layer)),
      num_layers(n),
      final_norm(final_norm_),
      aligned_memory(aligned) {
  reset();
}

void TransformerDecoderImpl::reset() {
  ETHEAD_CHECK(num_layers > 0, "transformer: num_layers must be positive, got ", num_layers);
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < num_layers; ++i)
    layers->push_back(TransformerDecoderLayer(layer_options, aligned_memory));
  if (final_norm) {
    norm = register_module(
        "norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({layer_options.d_model()})
                                         .eps(layer_options.layer_norm_eps())));
  }
}

at::Tensor TransformerDecoderImpl::forward(const at::Tensor& tgt, const at::Tensor& memory,
                                           const at::Tensor& tgt_mask,
                                           const at::Tensor& memory_mask,
                                           const at::Tensor& tgt_key_padding_mask,
                                           const at::Tensor& memory_key_padding_mask) {
  at::Tensor x = tgt;
  for (const auto& layer : *layers) {
    x = layer->as<TransformerDecoderLayerImpl>()->forward(
        x, memory, tgt_mask, memory_mask, tgt_key_padding_mask, memory_key_padding_mask);
  }
  return final_norm ? norm(x) : x;
}

}  // namespace ethead::nn
