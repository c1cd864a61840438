// emotion2vec (Ma et al. 2023; base and plus-base), a data2vec 2.0 audio
// model, as torch::nn modules that follow the official model code (FunASR
// funasr/models/emotion2vec, from ddlBoJack/emotion2vec) so the published
// checkpoints load under their key names. The generators take their emotion
// features from it (paper, "Architecture").
//
// Forward (inference path of the official code): waveform layer norm (when
// `normalize`), the convolutional local encoder with layer norm, feature
// projection (layer norm + linear), the relative positional encoder (a stack
// of grouped convolutions) added once, ten learned extra tokens in front,
// ALiBi attention bias (data2vec's non-power-of-2 slopes) scaled by the learned
// per-head scale, the context encoder (`prenet_depth` blocks after a layer
// norm) and `depth` post-LN blocks with fused qkv. Extra tokens are removed
// from the outputs. A batch has rows of one length (no padding mask).
#ifndef ETHEAD_BACKBONES_EMOTION2VEC_H_
#define ETHEAD_BACKBONES_EMOTION2VEC_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/moduledict.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "ethead/core/config.h"

namespace ethead::backbones {

// Names follow the official config.yaml's model_conf (and modalities.audio).
struct Emotion2vecConfig {
  int64_t embed_dim = 768;
  int64_t depth = 8;
  int64_t num_heads = 12;
  double mlp_ratio = 4.0;
  double norm_eps = 1e-5;
  bool norm_affine = true;
  bool layer_norm_first = false;  // the published models are post-LN
  bool normalize = true;          // waveform layer norm before the encoder
  // modalities.audio
  int64_t prenet_depth = 4;
  int64_t num_extra_tokens = 10;
  int64_t num_alibi_heads = 12;
  bool use_alibi_encoder = true;
  bool learned_alibi_scale_per_layer = false;
  std::string feature_encoder_spec =
      "[(512, 10, 5)] + [(512, 3, 2)] * 4 + [(512,2,2)] + [(512,2,2)]";
  std::string extractor_mode = "layer_norm";
  int64_t conv_pos_width = 95;
  int64_t conv_pos_groups = 16;
  int64_t conv_pos_depth = 5;
  bool conv_pos_pre_ln = false;
  // Dropouts act only in training mode (fine-tuning).
  double encoder_dropout = 0.1, attention_dropout = 0.1, activation_dropout = 0.0,
         post_mlp_drop = 0.1, prenet_dropout = 0.1;

  static Emotion2vecConfig Base();
  // From a model_conf mapping (config.yaml read as JSON, or the config.json
  // written by scripts/convert_weights.py); a wrapping {"model_conf": ...} is
  // accepted and a model_type other than "emotion2vec" throws.
  static Emotion2vecConfig FromModelConf(const Json& j, const std::string& origin);
  void Validate() const;
  // (dim, kernel, stride) per conv layer, parsed from feature_encoder_spec.
  std::vector<std::tuple<int64_t, int64_t, int64_t>> ConvLayers() const;
  int64_t ReceptiveField() const;
  int64_t NumFrames(int64_t samples) const;
};

// The data2vec ALiBi slopes for `heads` heads (geometric for powers of two,
// interleaved from the next power of two otherwise), as the reference builds them.
std::vector<double> AlibiSlopes(int64_t heads);

struct Emotion2vecOutput {
  // depth + 1 tensors of (B, T, C): the context encoder's output, then every
  // main block's output, extra tokens removed.
  std::vector<at::Tensor> hidden_states;
  const at::Tensor& frames() const { return hidden_states.back(); }  // (B, T, C)
  at::Tensor utterance() const;                                      // (B, C): mean over T
};

// The modules below follow nn/'s style (options, reset(), public members):
// every one takes the model's Emotion2vecConfig as its options and registers
// its parameters and submodules under the official names, one class per
// module (or nn.Sequential) of the reference that holds parameters, so that
// named_parameters() gives the checkpoint's keys and clone() works. Members
// registered under a Sequential index say which in a comment.

// attn of a data2vec "AltBlock": fused qkv, attention with an additive bias
// (on the first heads when it has fewer), output projection.
class Emotion2vecAttentionImpl : public torch::nn::Cloneable<Emotion2vecAttentionImpl> {
 public:
  explicit Emotion2vecAttentionImpl(Emotion2vecConfig options);
  void reset() override;
  // x (B, N, C), bias (1 or B, H, N, N) or undefined -> (B, N, C), before
  // the block's dropout.
  at::Tensor forward(const at::Tensor& x, const at::Tensor& bias);

  Emotion2vecConfig options;
  torch::nn::Linear qkv{nullptr}, proj{nullptr};
};
TORCH_MODULE(Emotion2vecAttention);

// mlp of an AltBlock: fc1 -> GELU -> (activation dropout) -> fc2.
class Emotion2vecMlpImpl : public torch::nn::Cloneable<Emotion2vecMlpImpl> {
 public:
  explicit Emotion2vecMlpImpl(Emotion2vecConfig options);
  void reset() override;
  // x (B, N, C) -> (B, N, C)
  at::Tensor forward(const at::Tensor& x);

  Emotion2vecConfig options;
  torch::nn::Linear fc1{nullptr}, fc2{nullptr};
};
TORCH_MODULE(Emotion2vecMlp);

// One data2vec "AltBlock" (post-LN): x = norm2(r + mlp(r)), r = norm1(x + attn(x)).
class Emotion2vecBlockImpl : public torch::nn::Cloneable<Emotion2vecBlockImpl> {
 public:
  explicit Emotion2vecBlockImpl(Emotion2vecConfig options);
  void reset() override;
  // x (B, N, C), bias (1 or B, H, N, N) -> (B, N, C)
  at::Tensor forward(const at::Tensor& x, const at::Tensor& bias);

  Emotion2vecConfig options;
  torch::nn::LayerNorm norm1{nullptr};
  Emotion2vecAttention attn{nullptr};
  torch::nn::LayerNorm norm2{nullptr};
  Emotion2vecMlp mlp{nullptr};
};
TORCH_MODULE(Emotion2vecBlock);

// local_encoder.conv_layers.<i>.2: Sequential(TransposeLast, Fp32LayerNorm,
// TransposeLast), the layer norm over channels at index 1.
class Emotion2vecConvNormImpl : public torch::nn::Cloneable<Emotion2vecConvNormImpl> {
 public:
  Emotion2vecConvNormImpl(Emotion2vecConfig options, int64_t layer_id);
  void reset() override;

  Emotion2vecConfig options;
  int64_t layer_id;
  torch::nn::LayerNorm layer_norm{nullptr};  // "1"
};
TORCH_MODULE(Emotion2vecConvNorm);

// local_encoder.conv_layers.<i>: Sequential(Conv1d, Dropout, the norm above,
// GELU), layer i of ConvLayers().
class Emotion2vecConvLayerImpl : public torch::nn::Cloneable<Emotion2vecConvLayerImpl> {
 public:
  Emotion2vecConvLayerImpl(Emotion2vecConfig options, int64_t layer_id);
  void reset() override;

  Emotion2vecConfig options;
  int64_t layer_id;
  torch::nn::Conv1d conv{nullptr};    // "0"
  Emotion2vecConvNorm norm{nullptr};  // "2"
};
TORCH_MODULE(Emotion2vecConvLayer);

// local_encoder: the convolutional feature extractor.
class Emotion2vecLocalEncoderImpl : public torch::nn::Cloneable<Emotion2vecLocalEncoderImpl> {
 public:
  explicit Emotion2vecLocalEncoderImpl(Emotion2vecConfig options);
  void reset() override;

  Emotion2vecConfig options;
  torch::nn::ModuleList conv_layers{nullptr};  // of Emotion2vecConvLayer
};
TORCH_MODULE(Emotion2vecLocalEncoder);

// project_features: Sequential(TransposeLast, LayerNorm, Linear).
class Emotion2vecProjectFeaturesImpl : public torch::nn::Cloneable<Emotion2vecProjectFeaturesImpl> {
 public:
  explicit Emotion2vecProjectFeaturesImpl(Emotion2vecConfig options);
  void reset() override;

  Emotion2vecConfig options;
  torch::nn::LayerNorm layer_norm{nullptr};  // "1"
  torch::nn::Linear linear{nullptr};         // "2"
};
TORCH_MODULE(Emotion2vecProjectFeatures);

// One block of the relative positional encoder: Sequential(Conv1d, SamePad,
// TransposeLast, LayerNorm (no affine), TransposeLast, GELU).
class Emotion2vecPositionalConvImpl : public torch::nn::Cloneable<Emotion2vecPositionalConvImpl> {
 public:
  explicit Emotion2vecPositionalConvImpl(Emotion2vecConfig options);
  void reset() override;
  // x (B, C, T) -> (B, C, T)
  at::Tensor forward(const at::Tensor& x);

  Emotion2vecConfig options;
  torch::nn::Conv1d conv{nullptr};  // "0"
};
TORCH_MODULE(Emotion2vecPositionalConv);

// relative_positional_encoder: Sequential(TransposeLast, conv_pos_depth
// blocks at 1..depth, TransposeLast); with conv_pos_pre_ln, Sequential(
// LayerNorm, that), the same module without the pre-LN at index 1.
class Emotion2vecPositionalEncoderImpl
    : public torch::nn::Cloneable<Emotion2vecPositionalEncoderImpl> {
 public:
  explicit Emotion2vecPositionalEncoderImpl(Emotion2vecConfig options);
  void reset() override;
  // x (B, T, C) -> the positional embedding (B, T, C), to be added to x.
  at::Tensor forward(const at::Tensor& x);

  Emotion2vecConfig options;
  std::vector<Emotion2vecPositionalConv> blocks;            // "1".."depth" (no pre-LN)
  torch::nn::LayerNorm pre_ln{nullptr};                     // "0" (pre-LN)
  std::shared_ptr<Emotion2vecPositionalEncoderImpl> inner;  // "1" (pre-LN)
};
TORCH_MODULE(Emotion2vecPositionalEncoder);

// context_encoder (data2vec's BlockEncoder): norm, then the prenet blocks.
class Emotion2vecContextEncoderImpl : public torch::nn::Cloneable<Emotion2vecContextEncoderImpl> {
 public:
  explicit Emotion2vecContextEncoderImpl(Emotion2vecConfig options);
  void reset() override;

  Emotion2vecConfig options;
  torch::nn::ModuleList blocks{nullptr};  // prenet_depth Emotion2vecBlock
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(Emotion2vecContextEncoder);

// modality_encoders.AUDIO (data2vec's AudioEncoder, inference parts).
class Emotion2vecAudioEncoderImpl : public torch::nn::Cloneable<Emotion2vecAudioEncoderImpl> {
 public:
  explicit Emotion2vecAudioEncoderImpl(Emotion2vecConfig options);
  void reset() override;

  Emotion2vecConfig options;
  Emotion2vecLocalEncoder local_encoder{nullptr};
  Emotion2vecProjectFeatures project_features{nullptr};
  Emotion2vecPositionalEncoder relative_positional_encoder{nullptr};
  at::Tensor extra_tokens;  // (1, E, C)
  at::Tensor alibi_scale;   // (1 or L, 1, H, 1, 1); undefined without the ALiBi encoder
  Emotion2vecContextEncoder context_encoder{nullptr};
};
TORCH_MODULE(Emotion2vecAudioEncoder);

class Emotion2vecImpl : public torch::nn::Cloneable<Emotion2vecImpl> {
 public:
  explicit Emotion2vecImpl(Emotion2vecConfig options);
  void reset() override;  // validates the options
  // waveform (B, S) at 16 kHz, S >= ReceptiveField() -> hidden states (B, T, C).
  Emotion2vecOutput forward(const at::Tensor& waveform);

  // Fine-tuning (paper: last 6 of 8): only the last `n` of the `depth` main
  // blocks require gradients; everything before them runs without autograd.
  // n = depth (or more) trains all blocks again (the local and context
  // encoders stay frozen only while n < depth). reset() trains all.
  void TrainOnlyLastBlocks(int64_t n);
  int64_t trainable_blocks() const { return trainable_blocks_; }

  // modality_encoders["AUDIO"]
  Emotion2vecAudioEncoderImpl& audio_encoder();

  Emotion2vecConfig options;
  at::Tensor alibi_slopes;                           // (H) buffer, not in checkpoints
  torch::nn::ModuleDict modality_encoders{nullptr};  // {"AUDIO": Emotion2vecAudioEncoder}
  torch::nn::ModuleList blocks{nullptr};             // depth Emotion2vecBlock

 private:
  at::Tensor AlibiBias(int64_t frames, const at::Tensor& like);
  int64_t trainable_blocks_ = 0;
};
TORCH_MODULE(Emotion2vec);

// Builds emotion2vec from `weights` (.safetensors with the official key names)
// and its config: `config_path`, or the first of <stem>.json, config.json,
// <stem>.yaml, config.yaml beside the weights (YAML: the distribution's
// config.yaml, its model_conf). Pre-training leftovers (decoder, EMA, the
// classification head `proj`) are ignored; all other problems are listed.
Emotion2vec LoadEmotion2vec(const std::string& weights, const std::string& config_path = "");

}  // namespace ethead::backbones

#endif  // ETHEAD_BACKBONES_EMOTION2VEC_H_
