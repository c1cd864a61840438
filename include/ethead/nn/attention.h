// Multi-head attention with fused input projections on scaled-dot-product
// attention, free of host synchronisation (so it can be captured in CUDA
// graphs): torch::nn::MultiheadAttention calls Tensor::equal on its inputs,
// which synchronises. Parameters carry PyTorch's nn.MultiheadAttention names
// (in_proj_weight (3E, E), in_proj_bias (3E), out_proj.{weight,bias}), so
// state dicts of PyTorch models (DiffPoseTalk's decoder among them) load 1:1.
//
// Masks follow nn.MultiheadAttention: a boolean mask is true where attention
// is NOT allowed; a floating mask is added to the logits. On LibTorch 2.x the
// kernel is at::scaled_dot_product_attention (flash / memory-efficient where
// eligible); on 1.13 the same arithmetic is written out.
#ifndef ETHEAD_NN_ATTENTION_H_
#define ETHEAD_NN_ATTENTION_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "ethead/nn/options.h"

namespace ethead::nn {

// softmax(q kᵀ / √d + mask) v on (B, H, Lq, D) x (B, H, Lk, D) -> (B, H, Lq, D).
// `mask`: undefined, or boolean/additive broadcastable to (B, H, Lq, Lk),
// boolean true = not allowed.
at::Tensor ScaledDotProductAttention(const at::Tensor& q, const at::Tensor& k, const at::Tensor& v,
                                     const at::Tensor& mask, double dropout_p, bool training);

// Combines an attention mask (Lq, Lk) or (B, Lq, Lk) and a key padding mask
// (B, Lk) (true = padded) into one mask broadcastable to (B, H, Lq, Lk), in the
// convention above (boolean stays boolean unless either input is additive).
at::Tensor MergeMasks(const at::Tensor& attn_mask, const at::Tensor& key_padding_mask);

class MultiheadAttentionImpl : public torch::nn::Cloneable<MultiheadAttentionImpl> {
 public:
  explicit MultiheadAttentionImpl(MultiheadAttentionOptions options);
  void reset() override;

  // query (B, Lq, E), key and value (B, Lk, E) (batch first); returns (B, Lq, E).
  // When key and value are the same tensor as query (self-attention) one
  // fused (3E x E) product projects all three; when key is value
  // (cross-attention) one (2E x E) product projects both.
  at::Tensor forward(const at::Tensor& query, const at::Tensor& key, const at::Tensor& value,
                     const at::Tensor& attn_mask = {}, const at::Tensor& key_padding_mask = {});
  // The same for a diagonal attention mask, query i seeing only key i
  // (forward with AlignmentMask(L)), computed without the attention: the
  // softmax over one key is exactly 1, so output i = out_proj(W_v value_i +
  // b_v), and the q and k projections drop out. value (B, L, E) -> (B, L, E);
  // the queries' length must be L. In training, attention dropout keeps or
  // zeroes (and rescales) each head's v_i, as it would the head's one weight.
  at::Tensor ForwardAligned(const at::Tensor& value);

  MultiheadAttentionOptions options;
  at::Tensor in_proj_weight, in_proj_bias;
  torch::nn::Linear out_proj{nullptr};

 private:
  // x through rows [from, from + n) of the fused input projection.
  at::Tensor InProj(const at::Tensor& x, int64_t from, int64_t n) const;
};
TORCH_MODULE(MultiheadAttention);

}  // namespace ethead::nn

#endif  // ETHEAD_NN_ATTENTION_H_
