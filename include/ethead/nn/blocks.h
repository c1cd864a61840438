// Small shared blocks: a two-layer MLP, adaptive layer normalisation (AdaLN),
// the sinusoidal encoding table and the diffusion-timestep embedding, and the
// alignment mask of the cross-attention.
#ifndef ETHEAD_NN_BLOCKS_H_
#define ETHEAD_NN_BLOCKS_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include <utility>

#include "ethead/nn/options.h"

namespace ethead::nn {

// Linear(in, hidden) -> activation -> Linear(hidden, out); parameters "0.*" and
// "2.*" as in PyTorch's nn.Sequential(Linear, GELU, Linear).
class MlpImpl : public torch::nn::Cloneable<MlpImpl> {
 public:
  explicit MlpImpl(MlpOptions options);
  void reset() override;
  // x (..., in) -> (..., out)
  at::Tensor forward(const at::Tensor& x);

  MlpOptions options;
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Mlp);

// Adaptive layer normalisation: y = LN(x) · (1 + γ(c)) + β(c), where LN has no
// affine parameters and [γ, β] = proj(c). `proj` starts at zero, so an
// untrained AdaLN is a plain LayerNorm and the condition's influence is learnt
// (DiT's adaLN-Zero initialisation).
class AdaLayerNormImpl : public torch::nn::Cloneable<AdaLayerNormImpl> {
 public:
  explicit AdaLayerNormImpl(AdaLayerNormOptions options);
  void reset() override;
  // x (B, T, dim); cond (B, cond_dim) for one condition per sequence, or
  // (B, T, cond_dim) per frame -> (B, T, dim).
  at::Tensor forward(const at::Tensor& x, const at::Tensor& cond);

  // forward's two halves, for a condition that stays while x changes (the
  // emotion of a diffusion window, over all its steps): Modulation(cond) is
  // [1 + γ(c), β(c)], each (B, 1|T, dim); Modulate(x, m) is LN(x) · m[0] + m[1].
  std::pair<at::Tensor, at::Tensor> Modulation(const at::Tensor& cond);
  at::Tensor Modulate(const at::Tensor& x, const std::pair<at::Tensor, at::Tensor>& m) const;

  AdaLayerNormOptions options;
  torch::nn::Linear proj{nullptr};
};
TORCH_MODULE(AdaLayerNorm);

// The vanilla Transformer table (Vaswani et al.): pe[p, 2i] = sin(p / 10000^(2i/d)),
// pe[p, 2i+1] = cos(...). Shape (max_len, dim); dim must be even.
at::Tensor SinusoidalTable(int64_t max_len, int64_t dim);

// Diffusion-timestep embedding as DiffPoseTalk builds it: the sinusoidal
// table row of step t (a buffer "pe"), then Linear -> GELU -> Linear
// ("map.0", "map.2").
class TimestepEmbeddingImpl : public torch::nn::Cloneable<TimestepEmbeddingImpl> {
 public:
  explicit TimestepEmbeddingImpl(TimestepEmbeddingOptions options);
  void reset() override;
  // timesteps (B,) integer in [0, num_timesteps] -> (B, dim)
  at::Tensor forward(const at::Tensor& steps);

  TimestepEmbeddingOptions options;
  at::Tensor pe;
  Mlp map{nullptr};
};
TORCH_MODULE(TimestepEmbedding);

// Alignment mask of the cross-attention (FaceFormer): motion frame i may attend
// speech frame i only. Boolean (frames, frames), true = not allowed.
at::Tensor AlignmentMask(int64_t frames, const at::TensorOptions& options = {});

}  // namespace ethead::nn

#endif  // ETHEAD_NN_BLOCKS_H_
