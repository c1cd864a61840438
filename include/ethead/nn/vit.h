// The pre-LN Vision Transformer block (Dosovitskiy et al.; timm's
// VisionTransformer `Block`), on the project's scaled-dot-product attention
// (nn/attention.h, no host synchronisation): x + attn(norm1(x)), then
// x + mlp(norm2(x)). Parameters carry timm's names (norm1, attn.qkv,
// attn.proj, norm2, mlp.fc1, mlp.fc2), the names of the Audio-MAE, VideoMAE,
// DINO and iBOT encoders, so their state dicts map 1:1. Kept apart from
// transformer.h (PyTorch's decoder names) so that its users do not rebuild.
#ifndef ETHEAD_NN_VIT_H_
#define ETHEAD_NN_VIT_H_

#include <torch/arg.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <cstdint>

namespace ethead::nn {

struct VitBlockOptions {
  VitBlockOptions(int64_t dim, int64_t num_heads) : dim_(dim), num_heads_(num_heads) {}
  TORCH_ARG(int64_t, dim);
  TORCH_ARG(int64_t, num_heads);
  TORCH_ARG(double, mlp_ratio) = 4.0;  // hidden width of the MLP = mlp_ratio * dim
  TORCH_ARG(bool, qkv_bias) = true;
  TORCH_ARG(double, layer_norm_eps) = 1e-6;  // timm / MAE
  TORCH_ARG(double, attn_dropout) = 0.0;     // on the attention weights, training only
};

// timm's Attention: one fused qkv projection (3 dim x dim), heads, proj.
class VitAttentionImpl : public torch::nn::Cloneable<VitAttentionImpl> {
 public:
  explicit VitAttentionImpl(VitBlockOptions options);
  void reset() override;
  // x (B, L, dim) -> (B, L, dim). key_padding_mask: undefined or (B, L)
  // boolean, true = the key is padding (never attended).
  at::Tensor forward(const at::Tensor& x, const at::Tensor& key_padding_mask = {});

  VitBlockOptions options;
  torch::nn::Linear qkv{nullptr}, proj{nullptr};
};
TORCH_MODULE(VitAttention);

// timm's Mlp: fc1 -> GELU (exact) -> fc2.
class VitMlpImpl : public torch::nn::Cloneable<VitMlpImpl> {
 public:
  VitMlpImpl(int64_t dim, int64_t hidden);
  void reset() override;
  at::Tensor forward(const at::Tensor& x);  // (..., dim) -> (..., dim)

  int64_t dim, hidden;
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(VitMlp);

class VitBlockImpl : public torch::nn::Cloneable<VitBlockImpl> {
 public:
  explicit VitBlockImpl(VitBlockOptions options);
  void reset() override;
  // x (B, L, dim) -> (B, L, dim); key_padding_mask as VitAttention's.
  at::Tensor forward(const at::Tensor& x, const at::Tensor& key_padding_mask = {});

  VitBlockOptions options;
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  VitAttention attn{nullptr};
  VitMlp mlp{nullptr};
};
TORCH_MODULE(VitBlock);

}  // namespace ethead::nn

#endif  // ETHEAD_NN_VIT_H_
