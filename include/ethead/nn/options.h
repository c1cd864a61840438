// Options of the shared network blocks (torch::nn style: TORCH_ARG members
// with defaults). Kept apart from the module headers so that configs can use
// them without pulling in the modules.
#ifndef ETHEAD_NN_OPTIONS_H_
#define ETHEAD_NN_OPTIONS_H_

#include <torch/arg.h>

#include <cstdint>
#include <string>
#include <utility>

namespace ethead::nn {

struct MultiheadAttentionOptions {
  MultiheadAttentionOptions(int64_t embed_dim, int64_t num_heads)
      : embed_dim_(embed_dim), num_heads_(num_heads) {}
  TORCH_ARG(int64_t, embed_dim);
  TORCH_ARG(int64_t, num_heads);
  TORCH_ARG(double, dropout) = 0.0;  // on the attention weights, training only
  TORCH_ARG(bool, bias) = true;
};

struct TransformerDecoderLayerOptions {
  TransformerDecoderLayerOptions(int64_t d_model, int64_t nhead)
      : d_model_(d_model), nhead_(nhead), dim_feedforward_(4 * d_model) {}
  TORCH_ARG(int64_t, d_model);
  TORCH_ARG(int64_t, nhead);
  TORCH_ARG(int64_t, dim_feedforward);
  TORCH_ARG(double, dropout) = 0.1;
  TORCH_ARG(std::string, activation) = "gelu";  // "gelu" (exact) or "relu"
  TORCH_ARG(bool, norm_first) = false;          // false: post-LN, as PyTorch's default
  TORCH_ARG(double, layer_norm_eps) = 1e-5;
};

// `layer` is every layer's options; `final_norm` adds a LayerNorm after the
// last layer (PyTorch's `norm`); `aligned_memory`: target frame i attends to
// memory frame i only (TransformerDecoderLayer's option of that name).
struct TransformerDecoderOptions {
  TransformerDecoderOptions(TransformerDecoderLayerOptions layer, int64_t num_layers)
      : layer_(std::move(layer)), num_layers_(num_layers) {}
  TORCH_ARG(TransformerDecoderLayerOptions, layer);
  TORCH_ARG(int64_t, num_layers);
  TORCH_ARG(bool, final_norm) = false;
  TORCH_ARG(bool, aligned_memory) = false;
};

struct MlpOptions {
  MlpOptions(int64_t in, int64_t hidden, int64_t out) : in_(in), hidden_(hidden), out_(out) {}
  TORCH_ARG(int64_t, in);
  TORCH_ARG(int64_t, hidden);
  TORCH_ARG(int64_t, out);
  TORCH_ARG(std::string, activation) = "gelu";
};

// AdaLN of `dim` features modulated by a condition of `cond_dim` features.
struct AdaLayerNormOptions {
  AdaLayerNormOptions(int64_t dim, int64_t cond_dim) : dim_(dim), cond_dim_(cond_dim) {}
  TORCH_ARG(int64_t, dim);
  TORCH_ARG(int64_t, cond_dim);
  TORCH_ARG(double, eps) = 1e-5;
};

// Embedding of the diffusion timesteps 0..num_timesteps into `dim` features.
struct TimestepEmbeddingOptions {
  TimestepEmbeddingOptions(int64_t num_timesteps, int64_t dim)
      : num_timesteps_(num_timesteps), dim_(dim) {}
  TORCH_ARG(int64_t, num_timesteps);
  TORCH_ARG(int64_t, dim);
};

}  // namespace ethead::nn

#endif  // ETHEAD_NN_OPTIONS_H_
