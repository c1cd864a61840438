#include "ethead/nn/transformer.h"

#include <ATen/ATen.h>

#include "ethead/core/error.h"
#include "ethead/nn/linear.h"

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
  at::Tensor h = Linear(linear1, x);
  h = options.activation() == "gelu" ? at::gelu(h) : at::relu(h);
  return dropout3(Linear(linear2, dropout(h)));
}

template <typename CrossFn>
at::Tensor TransformerDecoderLayerImpl::Block(const at::Tensor& tgt, const CrossFn& cross,
                                              const at::Tensor& tgt_mask,
                                              const at::Tensor& tgt_key_padding_mask) {
  at::Tensor x = tgt;
  if (options.norm_first()) {
    at::Tensor n = norm1(x);
    x = x + dropout1(self_attn(n, n, n, tgt_mask, tgt_key_padding_mask));
    x = x + dropout2(cross(norm2(x)));
    return x + FeedForward(norm3(x));
  }
  x = norm1(x + dropout1(self_attn(x, x, x, tgt_mask, tgt_key_padding_mask)));
  x = norm2(x + dropout2(cross(x)));
  return norm3(x + FeedForward(x));
}

at::Tensor TransformerDecoderLayerImpl::forward(const at::Tensor& tgt, const at::Tensor& memory,
                                                const at::Tensor& tgt_mask,
                                                const at::Tensor& memory_mask,
                                                const at::Tensor& tgt_key_padding_mask,
                                                const at::Tensor& memory_key_padding_mask) {
  if (aligned_memory) {
    ETHEAD_CHECK(!memory_mask.defined() && !memory_key_padding_mask.defined(),
                 "transformer: an aligned-memory decoder takes no memory masks");
    return ForwardWithCross(tgt, Cross(memory), tgt_mask, tgt_key_padding_mask);
  }
  auto cross = [&](const at::Tensor& x) {
    return multihead_attn(x, memory, memory, memory_mask, memory_key_padding_mask);
  };
  return Block(tgt, cross, tgt_mask, tgt_key_padding_mask);
}

at::Tensor TransformerDecoderLayerImpl::Cross(const at::Tensor& memory) {
  ETHEAD_CHECK(aligned_memory, "transformer: Cross is for aligned-memory layers");
  return multihead_attn->ForwardAligned(memory);
}

at::Tensor TransformerDecoderLayerImpl::ForwardWithCross(const at::Tensor& tgt,
                                                         const at::Tensor& cross,
                                                         const at::Tensor& tgt_mask,
                                                         const at::Tensor& tgt_key_padding_mask) {
  ETHEAD_CHECK(aligned_memory, "transformer: ForwardWithCross is for aligned-memory layers");
  ETHEAD_CHECK(cross.dim() == 3 && cross.size(0) == tgt.size(0) && cross.size(1) == tgt.size(1),
               "transformer: aligned cross-attention output ", cross.sizes(), " for targets ",
               tgt.sizes());
  return Block(
      tgt, [&](const at::Tensor&) { return cross; }, tgt_mask, tgt_key_padding_mask);
}

TransformerDecoderImpl::TransformerDecoderImpl(TransformerDecoderOptions o)
    : options(std::move(o)) {
  reset();
}

void TransformerDecoderImpl::reset() {
  const int64_t num_layers = options.num_layers();
  ETHEAD_CHECK(num_layers > 0, "transformer: num_layers must be positive, got ", num_layers);
  const TransformerDecoderLayerOptions& layer = options.layer();
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < num_layers; ++i)
    layers->push_back(TransformerDecoderLayer(layer, options.aligned_memory()));
  if (options.final_norm()) {
    norm = register_module(
        "norm", torch::nn::LayerNorm(
                    torch::nn::LayerNormOptions({layer.d_model()}).eps(layer.layer_norm_eps())));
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
  return options.final_norm() ? norm(x) : x;
}

std::vector<at::Tensor> TransformerDecoderImpl::Cross(const at::Tensor& memory) {
  std::vector<at::Tensor> out;
  for (const auto& layer : *layers)
    out.push_back(layer->as<TransformerDecoderLayerImpl>()->Cross(memory));
  return out;
}

at::Tensor TransformerDecoderImpl::ForwardWithCross(const at::Tensor& tgt,
                                                    const std::vector<at::Tensor>& cross,
                                                    const at::Tensor& tgt_mask,
                                                    const at::Tensor& tgt_key_padding_mask) {
  const int64_t num_layers = options.num_layers();
  ETHEAD_CHECK(static_cast<int64_t>(cross.size()) == num_layers, "transformer: ", cross.size(),
               " cross-attention outputs for ", num_layers, " layers");
  at::Tensor x = tgt;
  for (int64_t i = 0; i < num_layers; ++i) {
    x = layers[i]->as<TransformerDecoderLayerImpl>()->ForwardWithCross(x, cross[i], tgt_mask,
                                                                       tgt_key_padding_mask);
  }
  return options.final_norm() ? norm(x) : x;
}

}  // namespace ethead::nn
