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

#include <torch/nn/module.h>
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

class WavLMFeatureEncoderImpl : public torch::nn::Module {
 public:
  explicit WavLMFeatureEncoderImpl(const WavLMConfig& config);
  // waveform (B, S) -> (B, conv_dim[-1], T)
  at::Tensor forward(const at::Tensor& waveform);

 private:
  WavLMConfig config_;
  torch::nn::ModuleList conv_layers_{nullptr};
  std::vector<torch::nn::Conv1d> convs_;
  std::vector<torch::nn::GroupNorm> group_norms_;  // layer 0 in "group" mode
  std::vector<torch::nn::LayerNorm> layer_norms_;  // every layer in "layer" mode
};
TORCH_MODULE(WavLMFeatureEncoder);

class WavLMAttentionImpl : public torch::nn::Module {
 public:
  WavLMAttentionImpl(const WavLMConfig& config, bool has_relative_position_bias);
  // x (B, T, C); position_bias (B or 1, H, T, T) from layer 0 (undefined: compute it).
  // Returns the attention output (B, T, C); `position_bias` is set to the
  // ungated bias for the next layers.
  at::Tensor forward(const at::Tensor& x, at::Tensor& position_bias);
  // The bucketed relative position bias (1, H, T, T), on the embedding's device.
  at::Tensor ComputeBias(int64_t length);

 private:
  WavLMConfig config_;
  torch::nn::Linear q_proj_{nullptr}, k_proj_{nullptr}, v_proj_{nullptr}, out_proj_{nullptr};
  torch::nn::Linear gru_rel_pos_linear_{nullptr};
  at::Tensor gru_rel_pos_const_;  // (1, H, 1, 1)
  torch::nn::Embedding rel_attn_embed_{nullptr};
};
TORCH_MODULE(WavLMAttention);

class WavLMEncoderLayerImpl : public torch::nn::Module {
 public:
  WavLMEncoderLayerImpl(const WavLMConfig& config, bool has_relative_position_bias);
  // x (B, T, C) -> (B, T, C)
  at::Tensor forward(const at::Tensor& x, at::Tensor& position_bias);

 private:
  WavLMConfig config_;
  WavLMAttention attention_{nullptr};
  torch::nn::LayerNorm layer_norm_{nullptr}, final_layer_norm_{nullptr};
  torch::nn::Linear intermediate_dense_{nullptr}, output_dense_{nullptr};
};
TORCH_MODULE(WavLMEncoderLayer);

class WavLMImpl : public torch::nn::Module {
 public:
  explicit WavLMImpl(const WavLMConfig& config);
  // waveform (B, S) at 16 kHz, S >= ReceptiveField() -> hidden states (B, T, C).
  WavLMOutput forward(const at::Tensor& waveform);

  const WavLMConfig& config() const { return config_; }
  // Fine-tuning: keep the convolutional feature extractor fixed (its
  // parameters stop requiring gradients and it runs without autograd) while
  // the projection and the Transformer train.
  void FreezeFeatureExtractor(bool freeze = true);
  bool feature_extractor_frozen() const { return frozen_; }

 private:
  WavLMConfig config_;
  bool frozen_ = false;
  WavLMFeatureEncoder feature_extractor_{nullptr};
  torch::nn::LayerNorm fp_layer_norm_{nullptr};
  torch::nn::Linear fp_projection_{nullptr};
  torch::nn::Conv1d pos_conv_{nullptr};
  torch::nn::LayerNorm enc_layer_norm_{nullptr};
  std::vector<WavLMEncoderLayer> layers_;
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
