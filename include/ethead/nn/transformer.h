// Transformer decoder blocks on ethead's MultiheadAttention, with the
// parameter names of PyTorch's nn.TransformerDecoderLayer / nn.TransformerDecoder
// (self_attn, multihead_attn, linear1, linear2, norm1..3; layers.<i>.*), so
// DiffPoseTalk-style checkpoints map 1:1. Post-LN by default (PyTorch's
// norm_first=False), pre-LN as an option.
#ifndef ETHEAD_NN_TRANSFORMER_H_
#define ETHEAD_NN_TRANSFORMER_H_

#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/dropout.h>
#include <torch/nn/modules/normalization.h>

#include <vector>

#include "ethead/nn/attention.h"

namespace ethead::nn {

class TransformerDecoderLayerImpl : public torch::nn::Cloneable<TransformerDecoderLayerImpl> {
 public:
  // `aligned_memory`: target frame i attends to memory frame i only (S = T;
  // the cross-attention of AlignmentMask(T), through
  // MultiheadAttention::ForwardAligned); forward then takes no memory masks.
  explicit TransformerDecoderLayerImpl(TransformerDecoderLayerOptions options,
                                       bool aligned_memory = false);
  void reset() override;

  // tgt (B, T, E), memory (B, S, E) -> (B, T, E). Masks as in attention.h:
  // tgt_mask (T, T), memory_mask (T, S) or batched (B, T, S); key padding
  // masks (B, T) and (B, S), true = padded.
  at::Tensor forward(const at::Tensor& tgt, const at::Tensor& memory,
                     const at::Tensor& tgt_mask = {}, const at::Tensor& memory_mask = {},
                     const at::Tensor& tgt_key_padding_mask = {},
                     const at::Tensor& memory_key_padding_mask = {});

  // An aligned-memory layer's cross-attention output depends on the memory
  // alone: Cross(memory) (B, T, E) is it, and ForwardWithCross the layer with
  // it in place of the memory (forward = ForwardWithCross(tgt, Cross(memory))).
  at::Tensor Cross(const at::Tensor& memory);
  at::Tensor ForwardWithCross(const at::Tensor& tgt, const at::Tensor& cross,
                              const at::Tensor& tgt_mask = {},
                              const at::Tensor& tgt_key_padding_mask = {});

  TransformerDecoderLayerOptions options;
  bool aligned_memory;
  MultiheadAttention self_attn{nullptr}, multihead_attn{nullptr};
  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr}, norm3{nullptr};
  torch::nn::Dropout dropout{nullptr}, dropout1{nullptr}, dropout2{nullptr}, dropout3{nullptr};

 private:
  at::Tensor FeedForward(const at::Tensor& x);
  // The block around a cross-attention `cross(x)` of the (normed) stream x.
  template <typename CrossFn>
  at::Tensor Block(const at::Tensor& tgt, const CrossFn& cross, const at::Tensor& tgt_mask,
                   const at::Tensor& tgt_key_padding_mask);
};
TORCH_MODULE(TransformerDecoderLayer);

class TransformerDecoderImpl : public torch::nn::Cloneable<TransformerDecoderImpl> {
 public:
  explicit TransformerDecoderImpl(TransformerDecoderOptions options);
  void reset() override;

  // As TransformerDecoderLayer::forward, through every layer.
  at::Tensor forward(const at::Tensor& tgt, const at::Tensor& memory,
                     const at::Tensor& tgt_mask = {}, const at::Tensor& memory_mask = {},
                     const at::Tensor& tgt_key_padding_mask = {},
                     const at::Tensor& memory_key_padding_mask = {});

  // For aligned_memory: every layer's Cross(memory), which a diffusion sampler
  // computes once per window instead of once per step, and forward on them.
  std::vector<at::Tensor> Cross(const at::Tensor& memory);
  at::Tensor ForwardWithCross(const at::Tensor& tgt, const std::vector<at::Tensor>& cross,
                              const at::Tensor& tgt_mask = {},
                              const at::Tensor& tgt_key_padding_mask = {});

  TransformerDecoderOptions options;
  torch::nn::ModuleList layers{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(TransformerDecoder);

}  // namespace ethead::nn

#endif  // ETHEAD_NN_TRANSFORMER_H_
