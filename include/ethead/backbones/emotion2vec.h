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

#include <torch/nn/module.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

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
  // written by tools/convert_weights.py); a wrapping {"model_conf": ...} is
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

// One data2vec "AltBlock": fused-qkv attention with an additive bias, GELU MLP.
class Emotion2vecBlockImpl : public torch::nn::Module {
 public:
  explicit Emotion2vecBlockImpl(const Emotion2vecConfig& config);
  // x (B, N, C), bias (1 or B, H, N, N) -> (B, N, C)
  at::Tensor forward(const at::Tensor& x, const at::Tensor& bias);

 private:
  Emotion2vecConfig config_;
  torch::nn::LayerNorm norm1_{nullptr}, norm2_{nullptr};
  torch::nn::Linear qkv_{nullptr}, proj_{nullptr}, fc1_{nullptr}, fc2_{nullptr};
};
TORCH_MODULE(Emotion2vecBlock);

class Emotion2vecImpl : public torch::nn::Module {
 public:
  explicit Emotion2vecImpl(const Emotion2vecConfig& config);
  // waveform (B, S) at 16 kHz, S >= ReceptiveField() -> hidden states (B, T, C).
  Emotion2vecOutput forward(const at::Tensor& waveform);

  const Emotion2vecConfig& config() const { return config_; }
  // Fine-tuning (paper: last 6 of 8): only the last `n` of the `depth` main
  // blocks require gradients; everything before them runs without autograd.
  // n = depth (or more) trains all blocks again (the local and context
  // encoders stay frozen only while n < depth).
  void TrainOnlyLastBlocks(int64_t n);
  int64_t trainable_blocks() const { return trainable_blocks_; }

 private:
  at::Tensor AlibiBias(int64_t frames, const at::Tensor& like);
  Emotion2vecConfig config_;
  int64_t trainable_blocks_;
  std::vector<torch::nn::Conv1d> local_convs_;
  std::vector<torch::nn::LayerNorm> local_norms_;
  torch::nn::LayerNorm pf_norm_{nullptr};
  torch::nn::Linear pf_linear_{nullptr};
  std::vector<torch::nn::Conv1d> pos_convs_;
  torch::nn::LayerNorm pos_pre_ln_{nullptr};
  at::Tensor extra_tokens_;  // (1, E, C)
  at::Tensor alibi_scale_;   // (1 or L, 1, H, 1, 1)
  at::Tensor alibi_slopes_;  // (H) buffer, not in checkpoints
  torch::nn::LayerNorm context_norm_{nullptr};
  std::vector<Emotion2vecBlock> context_blocks_;
  std::vector<Emotion2vecBlock> blocks_;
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
