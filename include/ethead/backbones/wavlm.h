// WavLM (Chen et al. 2022) as torch::nn modules that follow HF transformers'
// WavLMModel (modeling_wavlm.py) layer for layer, so that the published
// checkpoints (microsoft/wavlm-base, -base-plus, -large) load under their HF
// key names and give the same hidden states. The generators take their
// content features from it (paper, "Architecture").
//
// Parts: the convolutional feature extractor ("group": group norm on the first
// layer, base/base-plus; "layer": layer norm on every layer, large), feature
// projection, the convolutional positional embedding (weight norm folded into
// a plain weight when loading), the Transformer encoder with WavLM's gated
// relative position bias (bucketed, computed in layer 0 and passed on), post-LN
// (base) or pre-LN "stable layer norm" (large). Inputs are whole utterances:
// a batch has rows of one length (no padding mask).
#ifndef ETHEAD_BACKBONES_WAVLM_H_
#define ETHEAD_BACKBONES_WAVLM_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/embedding.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <string>
#include <vector>

#include "ethead/core/config.h"

namespace ethead::backbones {

// The architecture, with the meaning and names of HF's WavLMConfig (config.json).
struct WavLMConfig {
  std::vector<int64_t> conv_dim = {512, 512, 512, 512, 512, 512, 512};
  std::vector<int64_t> conv_kernel = {10, 3, 3, 3, 3, 2, 2};
  std::vector<int64_t> conv_stride = {5, 2, 2, 2, 2, 2, 2};
  bool conv_bias = false;
  std::string feat_extract_norm = "group";  // "group" | "layer"
  bool do_stable_layer_norm = false;        // pre-LN encoder (large)
  int64_t hidden_size = 768;
  int64_t num_hidden_layers = 12;
  int64_t num_attention_heads = 12;
  int64_t intermediate_size = 3072;
  int64_t num_conv_pos_embeddings = 128;
  int64_t num_conv_pos_embedding_groups = 16;
  int64_t num_buckets = 320;
  int64_t max_bucket_distance = 800;
  double layer_norm_eps = 1e-5;
  std::string hidden_act = "gelu";
  std::string feat_extract_activation = "gelu";
  // Dropouts act only in training mode (fine-tuning).
  double hidden_dropout = 0.1, attention_dropout = 0.1, activation_dropout = 0.0,
         feat_proj_dropout = 0.0;

  static WavLMConfig Base();
  static WavLMConfig BasePlus();  // same architecture as Base
  static WavLMConfig Large();
  // From a parsed HF config.json: known keys are read, the others (task heads,
  // masking, tokeniser ids) ignored; a model_type other than "wavlm" throws.
  static WavLMConfig FromHfJson(const Json& j, const std::string& origin);
  void Validate() const;
  // Samples one output frame sees (400 for the published models) and the hop (320).
  int64_t ReceptiveField() const;
  int64_t Hop() const;
  // Output frames for `samples` input samples: floor((samples - 400) / 320) + 1 for the
  // published models; 0 when shorter than the receptive field.
  int64_t NumFrames(int64_t samples) const;
};

// Outputs in HF order (transformers 5.x): `hidden_states` are (layers + 1)
// tensors of (B, T, hidden_size): the encoder input after the positional
// embedding (and, post-LN, its layer norm), then every layer's output.
// `last_hidden_state` is the last layer's output, with the encoder's final
// layer norm for pre-LN (large); post-LN it equals hidden_states.back().
struct WavLMOutput {
  std::vector<at::Tensor> hidden_states;
  at::Tensor last_hidden_state;  // (B, T, hidden_size)
  at::Tensor extract_features;   // (B, T, conv_dim[-1]): layer-normed conv features
  const at::Tensor& last() const { return last_hidden_state; }
};

// The modules below follow nn/'s style (options, reset(), public members):
// every one takes the model's WavLMConfig as its options and registers its
// parameters and submodules under HF's names, one class per HF module, so
// that named_parameters() gives the checkpoint's keys and clone() works.

// feature_extractor.conv_layers.<i> (HF's WavLM{Group,Layer,No}NormConvLayer):
// conv, then the layer's norm ("group": a GroupNorm on layer 0 only; "layer":
// a LayerNorm over channels on every layer), then GELU.
class WavLMConvLayerImpl : public torch::nn::Cloneable<WavLMConvLayerImpl> {
 public:
  WavLMConvLayerImpl(WavLMConfig options, int64_t layer_id);
  void reset() override;
  // x (B, C_in, S) -> (B, conv_dim[layer_id], S')
  at::Tensor forward(const at::Tensor& x);

  WavLMConfig options;
  int64_t layer_id;
  torch::nn::Conv1d conv{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};  // "layer" mode
  torch::nn::GroupNorm group_norm{nullptr};  // "group" mode, layer 0; key "layer_norm" as in HF
};
TORCH_MODULE(WavLMConvLayer);

class WavLMFeatureEncoderImpl : public torch::nn::Cloneable<WavLMFeatureEncoderImpl> {
 public:
  explicit WavLMFeatureEncoderImpl(WavLMConfig options);
  void reset() override;
  // waveform (B, S) -> (B, conv_dim[-1], T)
  at::Tensor forward(const at::Tensor& waveform);

  WavLMConfig options;
  torch::nn::ModuleList conv_layers{nullptr};  // of WavLMConvLayer
};
TORCH_MODULE(WavLMFeatureEncoder);

// feature_projection: layer norm of the conv features (WavLMOutput's
// extract_features), then the projection to hidden_size.
class WavLMFeatureProjectionImpl : public torch::nn::Cloneable<WavLMFeatureProjectionImpl> {
 public:
  explicit WavLMFeatureProjectionImpl(WavLMConfig options);
  void reset() override;

  WavLMConfig options;
  torch::nn::LayerNorm layer_norm{nullptr};
  torch::nn::Linear projection{nullptr};
};
TORCH_MODULE(WavLMFeatureProjection);

// encoder.pos_conv_embed: the convolutional positional embedding (weight
// norm folded into conv.weight by LoadWavLM).
class WavLMPositionalConvEmbeddingImpl
    : public torch::nn::Cloneable<WavLMPositionalConvEmbeddingImpl> {
 public:
  explicit WavLMPositionalConvEmbeddingImpl(WavLMConfig options);
  void reset() override;
  // x (B, T, C) -> the embedding (B, T, C), to be added to x; an even kernel
  // drops the last frame (HF's SamePad).
  at::Tensor forward(const at::Tensor& x);

  WavLMConfig options;
  torch::nn::Conv1d conv{nullptr};
};
TORCH_MODULE(WavLMPositionalConvEmbedding);

class WavLMAttentionImpl : public torch::nn::Cloneable<WavLMAttentionImpl> {
 public:
  // Layer 0 has the relative position embedding (rel_attn_embed) and computes
  // the bias for all layers.
  WavLMAttentionImpl(WavLMConfig options, bool has_relative_position_bias);
  void reset() override;
  // x (B, T, C); position_bias (B or 1, H, T, T) from layer 0 (undefined: compute it).
  // Returns the attention output (B, T, C); `position_bias` is set to the
  // ungated bias for the next layers.
  at::Tensor forward(const at::Tensor& x, at::Tensor& position_bias);
  // The bucketed relative position bias (1, H, T, T), on the embedding's device.
  at::Tensor ComputeBias(int64_t length);

  WavLMConfig options;
  bool has_relative_position_bias;
  torch::nn::Linear k_proj{nullptr}, v_proj{nullptr}, q_proj{nullptr}, out_proj{nullptr};
  at::Tensor gru_rel_pos_const;  // (1, H, 1, 1)
  torch::nn::Linear gru_rel_pos_linear{nullptr};
  torch::nn::Embedding rel_attn_embed{nullptr};
};
TORCH_MODULE(WavLMAttention);

// feed_forward of an encoder layer: intermediate_dense -> GELU -> output_dense,
// with the activation and hidden dropouts in training.
class WavLMFeedForwardImpl : public torch::nn::Cloneable<WavLMFeedForwardImpl> {
 public:
  explicit WavLMFeedForwardImpl(WavLMConfig options);
  void reset() override;
  // x (B, T, C) -> (B, T, C)
  at::Tensor forward(const at::Tensor& x);

  WavLMConfig options;
  torch::nn::Linear intermediate_dense{nullptr}, output_dense{nullptr};
};
TORCH_MODULE(WavLMFeedForward);

class WavLMEncoderLayerImpl : public torch::nn::Cloneable<WavLMEncoderLayerImpl> {
 public:
  WavLMEncoderLayerImpl(WavLMConfig options, bool has_relative_position_bias);
  void reset() override;
  // x (B, T, C) -> (B, T, C)
  at::Tensor forward(const at::Tensor& x, at::Tensor& position_bias);

  WavLMConfig options;
  bool has_relative_position_bias;
  WavLMAttention attention{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};
  WavLMFeedForward feed_forward{nullptr};
  torch::nn::LayerNorm final_layer_norm{nullptr};
};
TORCH_MODULE(WavLMEncoderLayer);

// encoder: the positional embedding, the layer norm (on the input post-LN, on
// the output pre-LN) and the layers (layer 0 with the position embedding).
class WavLMEncoderImpl : public torch::nn::Cloneable<WavLMEncoderImpl> {
 public:
  explicit WavLMEncoderImpl(WavLMConfig options);
  void reset() override;

  WavLMConfig options;
  WavLMPositionalConvEmbedding pos_conv_embed{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};
  torch::nn::ModuleList layers{nullptr};  // of WavLMEncoderLayer
};
TORCH_MODULE(WavLMEncoder);

class WavLMImpl : public torch::nn::Cloneable<WavLMImpl> {
 public:
  explicit WavLMImpl(WavLMConfig options);
  void reset() override;  // validates the options
  // waveform (B, S) at 16 kHz, S >= ReceptiveField() -> hidden states (B, T, C).
  WavLMOutput forward(const at::Tensor& waveform);

  // Fine-tuning: keep the convolutional feature extractor fixed (its
  // parameters stop requiring gradients and it runs without autograd) while
  // the projection and the Transformer train. reset() unfreezes.
  void FreezeFeatureExtractor(bool freeze = true);
  bool feature_extractor_frozen() const { return frozen_; }

  WavLMConfig options;
  WavLMFeatureEncoder feature_extractor{nullptr};
  WavLMFeatureProjection feature_projection{nullptr};
  WavLMEncoder encoder{nullptr};

 private:
  bool frozen_ = false;
};
TORCH_MODULE(WavLM);

// Builds WavLM from `weights` (.safetensors with HF key names; a "wavlm."
// prefix is accepted) and its config: `config_path`, or the first of
// <stem>.json, config.json beside the weights. Weight norm of the positional
// convolution is folded at load (weight_g/weight_v or
// parametrizations.weight.original0/original1). Missing, unexpected and
// mis-shaped tensors are all listed in the error; a checkpoint of another
// model says so.
WavLM LoadWavLM(const std::string& weights, const std::string& config_path = "");

}  // namespace ethead::backbones

#endif  // ETHEAD_BACKBONES_WAVLM_H_
