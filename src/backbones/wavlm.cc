#include "ethead/backbones/wavlm.h"

#include <ATen/ATen.h>
#include <torch/nn/functional/activation.h>
#include <torch/nn/functional/dropout.h>
#include <torch/types.h>
#include <torch/version.h>

#include <cmath>
#include <filesystem>
#include <utility>

#include "ethead/core/error.h"
#include "ethead/io/safetensors.h"
#include "ethead/io/state_dict.h"
#include "ethead/nn/linear.h"
#include "weights_util.h"

namespace ethead::backbones {

namespace F = torch::nn::functional;

WavLMConfig WavLMConfig::Base() { return WavLMConfig{}; }

WavLMConfig WavLMConfig::BasePlus() { return WavLMConfig{}; }

WavLMConfig WavLMConfig::Large() {
  WavLMConfig c;
  c.conv_bias = true;
  c.feat_extract_norm = "layer";
  c.do_stable_layer_norm = true;
  c.hidden_size = 1024;
  c.num_hidden_layers = 24;
  c.num_attention_heads = 16;
  c.intermediate_size = 4096;
  return c;
}

WavLMConfig WavLMConfig::FromHfJson(const Json& j, const std::string& origin) {
  ETHEAD_CHECK(j.is_object(), origin, ": a WavLM config must be a JSON object");
  std::string type = "wavlm";
  detail::Read(j, "model_type", &type, origin);
  ETHEAD_CHECK(type == "wavlm", origin, ": config is for model_type '", type,
               "', not 'wavlm' (is this the config of another model?)");
  WavLMConfig c;
  using detail::Read;
  Read(j, "conv_dim", &c.conv_dim, origin);
  Read(j, "conv_kernel", &c.conv_kernel, origin);
  Read(j, "conv_stride", &c.conv_stride, origin);
  Read(j, "conv_bias", &c.conv_bias, origin);
  Read(j, "feat_extract_norm", &c.feat_extract_norm, origin);
  Read(j, "do_stable_layer_norm", &c.do_stable_layer_norm, origin);
  Read(j, "hidden_size", &c.hidden_size, origin);
  Read(j, "num_hidden_layers", &c.num_hidden_layers, origin);
  Read(j, "num_attention_heads", &c.num_attention_heads, origin);
  Read(j, "intermediate_size", &c.intermediate_size, origin);
  Read(j, "num_conv_pos_embeddings", &c.num_conv_pos_embeddings, origin);
  Read(j, "num_conv_pos_embedding_groups", &c.num_conv_pos_embedding_groups, origin);
  Read(j, "num_buckets", &c.num_buckets, origin);
  Read(j, "max_bucket_distance", &c.max_bucket_distance, origin);
  Read(j, "layer_norm_eps", &c.layer_norm_eps, origin);
  Read(j, "hidden_act", &c.hidden_act, origin);
  Read(j, "feat_extract_activation", &c.feat_extract_activation, origin);
  Read(j, "hidden_dropout", &c.hidden_dropout, origin);
  Read(j, "attention_dropout", &c.attention_dropout, origin);
  Read(j, "activation_dropout", &c.activation_dropout, origin);
  Read(j, "feat_proj_dropout", &c.feat_proj_dropout, origin);
  bool adapter = false;
  Read(j, "add_adapter", &adapter, origin);
  ETHEAD_CHECK(!adapter, origin, ": add_adapter = true is not supported");
  WithContext(origin, [&] { c.Validate(); });
  return c;
}

void WavLMConfig::Validate() const {
  ETHEAD_CHECK(!conv_dim.empty() && conv_dim.size() == conv_kernel.size() &&
                   conv_dim.size() == conv_stride.size(),
               "conv_dim, conv_kernel and conv_stride must have one equal, non-zero length (got ",
               conv_dim.size(), ", ", conv_kernel.size(), ", ", conv_stride.size(), ")");
  ETHEAD_CHECK(feat_extract_norm == "group" || feat_extract_norm == "layer",
               "feat_extract_norm must be 'group' or 'layer', got '", feat_extract_norm, "'");
  ETHEAD_CHECK(hidden_size > 0 && num_attention_heads > 0 && hidden_size % num_attention_heads == 0,
               "hidden_size ", hidden_size, " must be a positive multiple of num_attention_heads ",
               num_attention_heads);
  ETHEAD_CHECK(hidden_size % num_conv_pos_embedding_groups == 0, "hidden_size ", hidden_size,
               " must be a multiple of num_conv_pos_embedding_groups ",
               num_conv_pos_embedding_groups);
  ETHEAD_CHECK(num_hidden_layers >= 1, "num_hidden_layers must be >= 1, got ", num_hidden_layers);
  ETHEAD_CHECK(num_buckets >= 4 && max_bucket_distance > num_buckets / 4, "num_buckets ",
               num_buckets, " / max_bucket_distance ", max_bucket_distance, " are out of range");
  ETHEAD_CHECK(hidden_act == "gelu", "hidden_act '", hidden_act, "' is not supported (gelu)");
  ETHEAD_CHECK(feat_extract_activation == "gelu", "feat_extract_activation '",
               feat_extract_activation, "' is not supported (gelu)");
}

int64_t WavLMConfig::ReceptiveField() const {
  int64_t rf = 1, jump = 1;
  for (size_t i = 0; i < conv_kernel.size(); ++i) {
    rf += (conv_kernel[i] - 1) * jump;
    jump *= conv_stride[i];
  }
  return rf;
}

int64_t WavLMConfig::Hop() const {
  int64_t h = 1;
  for (auto s : conv_stride) h *= s;
  return h;
}

int64_t WavLMConfig::NumFrames(int64_t samples) const {
  int64_t n = samples;
  for (size_t i = 0; i < conv_kernel.size(); ++i) {
    if (n < conv_kernel[i]) return 0;
    n = (n - conv_kernel[i]) / conv_stride[i] + 1;
  }
  return n;
}

// ------------------------------------------------------------------ feature extractor

WavLMConvLayerImpl::WavLMConvLayerImpl(WavLMConfig o, int64_t id)
    : options(std::move(o)), layer_id(id) {
  reset();
}

void WavLMConvLayerImpl::reset() {
  const WavLMConfig& c = options;
  ETHEAD_CHECK(layer_id >= 0 && layer_id < static_cast<int64_t>(c.conv_dim.size()),
               "WavLM: conv layer ", layer_id, " of ", c.conv_dim.size());
  const size_t i = static_cast<size_t>(layer_id);
  const int64_t in = i == 0 ? 1 : c.conv_dim[i - 1];
  conv = register_module(
      "conv", torch::nn::Conv1d(torch::nn::Conv1dOptions(in, c.conv_dim[i], c.conv_kernel[i])
                                    .stride(c.conv_stride[i])
                                    .bias(c.conv_bias)));
  if (c.feat_extract_norm == "layer") {
    layer_norm = register_module(
        "layer_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c.conv_dim[i]})));
  } else if (i == 0) {
    group_norm = register_module(
        "layer_norm", torch::nn::GroupNorm(
                          torch::nn::GroupNormOptions(c.conv_dim[0], c.conv_dim[0]).affine(true)));
  }
}

at::Tensor WavLMConvLayerImpl::forward(const at::Tensor& x) {
  at::Tensor y = conv->forward(x);
  if (!layer_norm.is_empty()) {
    y = layer_norm->forward(y.transpose(-2, -1)).transpose(-2, -1);
  } else if (!group_norm.is_empty()) {
    y = group_norm->forward(y);
  }
  return at::gelu(y);
}

WavLMFeatureEncoderImpl::WavLMFeatureEncoderImpl(WavLMConfig o) : options(std::move(o)) { reset(); }

void WavLMFeatureEncoderImpl::reset() {
  conv_layers = register_module("conv_layers", torch::nn::ModuleList());
  for (size_t i = 0; i < options.conv_dim.size(); ++i)
    conv_layers->push_back(WavLMConvLayer(options, static_cast<int64_t>(i)));
}

at::Tensor WavLMFeatureEncoderImpl::forward(const at::Tensor& waveform) {
  at::Tensor x = waveform.unsqueeze(1);  // (B, 1, S)
  for (const auto& layer : *conv_layers) x = layer->as<WavLMConvLayerImpl>()->forward(x);
  return x;
}

WavLMFeatureProjectionImpl::WavLMFeatureProjectionImpl(WavLMConfig o) : options(std::move(o)) {
  reset();
}

void WavLMFeatureProjectionImpl::reset() {
  const int64_t in = options.conv_dim.back();
  layer_norm = register_module(
      "layer_norm",
      torch::nn::LayerNorm(torch::nn::LayerNormOptions({in}).eps(options.layer_norm_eps)));
  projection = register_module("projection", torch::nn::Linear(in, options.hidden_size));
}

// --------------------------------------------------------------------------- attention

WavLMAttentionImpl::WavLMAttentionImpl(WavLMConfig o, bool relative_position_bias)
    : options(std::move(o)), has_relative_position_bias(relative_position_bias) {
  reset();
}

void WavLMAttentionImpl::reset() {
  const int64_t c = options.hidden_size, h = options.num_attention_heads;
  k_proj = register_module("k_proj", torch::nn::Linear(c, c));
  v_proj = register_module("v_proj", torch::nn::Linear(c, c));
  q_proj = register_module("q_proj", torch::nn::Linear(c, c));
  out_proj = register_module("out_proj", torch::nn::Linear(c, c));
  gru_rel_pos_const = register_parameter("gru_rel_pos_const", torch::ones({1, h, 1, 1}));
  gru_rel_pos_linear = register_module("gru_rel_pos_linear", torch::nn::Linear(c / h, 8));
  if (has_relative_position_bias) {
    rel_attn_embed =
        register_module("rel_attn_embed", torch::nn::Embedding(options.num_buckets, h));
  }
}

at::Tensor WavLMAttentionImpl::ComputeBias(int64_t length) {
  ETHEAD_CHECK(!rel_attn_embed.is_empty(), "WavLM: only layer 0 holds the position embedding");
  const auto dev = rel_attn_embed->weight.device();
  auto pos = torch::arange(length, torch::TensorOptions().dtype(torch::kLong).device(dev));
  at::Tensor rel = pos.unsqueeze(0) - pos.unsqueeze(1);  // memory - context, (T, T)
  // HF's _relative_positions_bucket, step by step (float32 log as the reference).
  const int64_t half = options.num_buckets / 2;
  at::Tensor buckets = (rel > 0).to(torch::kLong) * half;
  rel = rel.abs();
  const int64_t max_exact = half / 2;
  at::Tensor is_small = rel < max_exact;
  at::Tensor large = at::log(rel.to(torch::kFloat) / static_cast<double>(max_exact));
  large = large / std::log(static_cast<double>(options.max_bucket_distance) / max_exact);
  large = large * static_cast<double>(half - max_exact);
  at::Tensor large_b = (large + static_cast<double>(max_exact)).to(torch::kLong);
  large_b = at::minimum(large_b, at::full_like(large_b, half - 1));
  buckets = buckets + at::where(is_small, rel, large_b);
  at::Tensor values = rel_attn_embed->forward(buckets);  // (T, T, H)
  return values.permute({2, 0, 1}).unsqueeze(0);         // (1, H, T, T)
}

at::Tensor WavLMAttentionImpl::forward(const at::Tensor& x, at::Tensor& position_bias) {
  const int64_t b = x.size(0), t = x.size(1), c = x.size(2);
  const int64_t h = options.num_attention_heads, d = c / h;
  if (!position_bias.defined()) position_bias = ComputeBias(t);

  // Gate of the relative position bias from the (per-head) input.
  at::Tensor gated = x.view({b, t, h, d}).permute({0, 2, 1, 3});  // (B, H, T, D)
  at::Tensor proj = nn::Linear(gru_rel_pos_linear, gated).view({b, h, t, 2, 4}).sum(-1);
  auto gates = at::sigmoid(proj).chunk(2, -1);  // 2 x (B, H, T, 1)
  at::Tensor gate = gates[0] * (gates[1] * gru_rel_pos_const - 1.0) + 2.0;
  at::Tensor bias = gate * position_bias.to(x.scalar_type());  // (B, H, T, T)

  auto heads = [&](const at::Tensor& y) { return y.view({b, t, h, d}).transpose(1, 2); };
  at::Tensor q = heads(nn::Linear(q_proj, x));
  at::Tensor k = heads(nn::Linear(k_proj, x));
  at::Tensor v = heads(nn::Linear(v_proj, x));
#if TORCH_VERSION_MAJOR >= 2
  if (x.is_cuda()) {
    // Fused kernel with the additive bias; CPU keeps the explicit path the
    // parity tests cover.
    const double p = is_training() ? options.attention_dropout : 0.0;
    at::Tensor o = at::scaled_dot_product_attention(q, k, v, bias, p);
    return nn::Linear(out_proj, o.transpose(1, 2).reshape({b, t, c}));
  }
#endif
  q = q * std::pow(static_cast<double>(d), -0.5);
  at::Tensor scores = at::baddbmm(bias.reshape({b * h, t, t}), q.reshape({b * h, t, d}),
                                  k.reshape({b * h, t, d}).transpose(1, 2));
  at::Tensor probs = at::softmax(scores, -1, at::kFloat).to(x.scalar_type());
  if (is_training() && options.attention_dropout > 0)
    probs = at::dropout(probs, options.attention_dropout, true);
  at::Tensor out = at::bmm(probs, v.reshape({b * h, t, d}));  // (B*H, T, D)
  out = out.view({b, h, t, d}).transpose(1, 2).reshape({b, t, c});
  return nn::Linear(out_proj, out);
}

// ------------------------------------------------------------------------ encoder layer

WavLMFeedForwardImpl::WavLMFeedForwardImpl(WavLMConfig o) : options(std::move(o)) { reset(); }

void WavLMFeedForwardImpl::reset() {
  const int64_t c = options.hidden_size;
  intermediate_dense =
      register_module("intermediate_dense", torch::nn::Linear(c, options.intermediate_size));
  output_dense = register_module("output_dense", torch::nn::Linear(options.intermediate_size, c));
}

at::Tensor WavLMFeedForwardImpl::forward(const at::Tensor& x) {
  const bool train = is_training();
  at::Tensor z = at::gelu(nn::Linear(intermediate_dense, x));
  if (train && options.activation_dropout > 0) z = at::dropout(z, options.activation_dropout, true);
  z = nn::Linear(output_dense, z);
  if (train && options.hidden_dropout > 0) z = at::dropout(z, options.hidden_dropout, true);
  return z;
}

WavLMEncoderLayerImpl::WavLMEncoderLayerImpl(WavLMConfig o, bool relative_position_bias)
    : options(std::move(o)), has_relative_position_bias(relative_position_bias) {
  reset();
}

void WavLMEncoderLayerImpl::reset() {
  const int64_t c = options.hidden_size;
  attention = register_module("attention", WavLMAttention(options, has_relative_position_bias));
  auto ln = [&] {
    return torch::nn::LayerNorm(torch::nn::LayerNormOptions({c}).eps(options.layer_norm_eps));
  };
  layer_norm = register_module("layer_norm", ln());
  feed_forward = register_module("feed_forward", WavLMFeedForward(options));
  final_layer_norm = register_module("final_layer_norm", ln());
}

at::Tensor WavLMEncoderLayerImpl::forward(const at::Tensor& x, at::Tensor& position_bias) {
  const bool train = is_training();
  auto drop = [&](const at::Tensor& y) {
    return train && options.hidden_dropout > 0 ? at::dropout(y, options.hidden_dropout, true) : y;
  };
  if (options.do_stable_layer_norm) {
    at::Tensor h = x + drop(attention->forward(layer_norm->forward(x), position_bias));
    return h + feed_forward->forward(final_layer_norm->forward(h));
  }
  at::Tensor h = layer_norm->forward(x + drop(attention->forward(x, position_bias)));
  return final_layer_norm->forward(h + feed_forward->forward(h));
}

// -------------------------------------------------------------------------------- encoder

WavLMPositionalConvEmbeddingImpl::WavLMPositionalConvEmbeddingImpl(WavLMConfig o)
    : options(std::move(o)) {
  reset();
}

void WavLMPositionalConvEmbeddingImpl::reset() {
  const int64_t c = options.hidden_size;
  conv = register_module(
      "conv", torch::nn::Conv1d(torch::nn::Conv1dOptions(c, c, options.num_conv_pos_embeddings)
                                    .padding(options.num_conv_pos_embeddings / 2)
                                    .groups(options.num_conv_pos_embedding_groups)));
}

at::Tensor WavLMPositionalConvEmbeddingImpl::forward(const at::Tensor& x) {
  at::Tensor pos = conv->forward(x.transpose(1, 2));
  if (options.num_conv_pos_embeddings % 2 == 0) pos = pos.narrow(2, 0, pos.size(2) - 1);
  return at::gelu(pos).transpose(1, 2);
}

WavLMEncoderImpl::WavLMEncoderImpl(WavLMConfig o) : options(std::move(o)) { reset(); }

void WavLMEncoderImpl::reset() {
  pos_conv_embed = register_module("pos_conv_embed", WavLMPositionalConvEmbedding(options));
  layer_norm = register_module(
      "layer_norm",
      torch::nn::LayerNorm(
          torch::nn::LayerNormOptions({options.hidden_size}).eps(options.layer_norm_eps)));
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < options.num_hidden_layers; ++i)
    layers->push_back(WavLMEncoderLayer(options, /*has_relative_position_bias=*/i == 0));
}

// -------------------------------------------------------------------------------- model

WavLMImpl::WavLMImpl(WavLMConfig o) : options(std::move(o)) { reset(); }

void WavLMImpl::reset() {
  options.Validate();
  frozen_ = false;
  feature_extractor = register_module("feature_extractor", WavLMFeatureEncoder(options));
  feature_projection = register_module("feature_projection", WavLMFeatureProjection(options));
  encoder = register_module("encoder", WavLMEncoder(options));
}

void WavLMImpl::FreezeFeatureExtractor(bool freeze) {
  frozen_ = freeze;
  for (auto& p : feature_extractor->parameters()) p.set_requires_grad(!freeze);
}

WavLMOutput WavLMImpl::forward(const at::Tensor& waveform) {
  ETHEAD_CHECK(waveform.dim() == 2, "WavLM: expected a waveform batch (B, S), got ", waveform.dim(),
               " dimensions");
  const int64_t rf = options.ReceptiveField();
  ETHEAD_CHECK(waveform.size(1) >= rf, "WavLM: audio of ", waveform.size(1),
               " samples is shorter than the receptive field of ", rf, " samples (", rf / 16.0,
               " ms at 16 kHz)");
  const bool train = is_training();
  at::Tensor x = waveform.to(encoder->pos_conv_embed->conv->weight.scalar_type());
  at::Tensor features;
  if (frozen_) {
    torch::NoGradGuard no_grad;
    features = feature_extractor->forward(x);
  } else {
    features = feature_extractor->forward(x);
  }
  features = features.transpose(1, 2);  // (B, T, C_conv)
  WavLMOutput out;
  out.extract_features = feature_projection->layer_norm->forward(features);
  at::Tensor h = nn::Linear(feature_projection->projection, out.extract_features);
  if (train && options.feat_proj_dropout > 0) h = at::dropout(h, options.feat_proj_dropout, true);

  h = h + encoder->pos_conv_embed->forward(h);
  if (!options.do_stable_layer_norm) h = encoder->layer_norm->forward(h);
  if (train && options.hidden_dropout > 0) h = at::dropout(h, options.hidden_dropout, true);

  at::Tensor position_bias;  // computed by layer 0, shared by all layers
  out.hidden_states.reserve(encoder->layers->size() + 1);
  for (const auto& layer : *encoder->layers) {
    out.hidden_states.push_back(h);
    h = layer->as<WavLMEncoderLayerImpl>()->forward(h, position_bias);
  }
  // transformers 5.x (the reference the fixtures come from) keeps the last
  // layer's raw output in hidden_states and applies the final pre-LN layer norm
  // only to last_hidden_state (4.x put the normed state in both).
  out.hidden_states.push_back(h);
  out.last_hidden_state = options.do_stable_layer_norm ? encoder->layer_norm->forward(h) : h;
  return out;
}

// ------------------------------------------------------------------------------ loading

namespace {

bool WavLMIgnorable(const std::string& k) {
  static const char* kPrefixes[] = {"quantizer.",   "project_q.", "project_hid.",
                                    "lm_head.",     "projector.", "classifier.",
                                    "tdnn.",        "objective.", "feature_extractor_adapter.",
                                    "layer_weights"};
  if (k == "masked_spec_embed") return true;
  for (const char* p : kPrefixes)
    if (k.rfind(p, 0) == 0) return true;
  return false;
}

}  // namespace

WavLM LoadWavLM(const std::string& weights, const std::string& config_path) {
  namespace fs = std::filesystem;
  return WithContext("loading WavLM from '" + weights + "'", [&] {
    io::SafeTensorsFile file(weights);
    io::TensorMap raw = file.GetAll();
    io::TensorMap t;
    for (auto& [k, v] : raw) {
      std::string name = k.rfind("wavlm.", 0) == 0 ? k.substr(6) : k;
      t[name] = v;
    }
    const std::string sig = "encoder.pos_conv_embed.conv.bias";
    if (!t.count(sig)) {
      std::string hint;
      for (auto& [k, v] : t) {
        if (k.rfind("modality_encoders.", 0) == 0) {
          hint = " (its keys are those of an emotion2vec checkpoint: use the emotion2vec model)";
          break;
        }
      }
      ETHEAD_FAIL("'", weights, "' holds no WavLM weights: key '", sig, "' is absent", hint);
    }
    // Fold weight norm (dim = 2: one magnitude per kernel tap) into a plain weight.
    const std::string p = "encoder.pos_conv_embed.conv.";
    std::string gk = p + "weight_g", vk = p + "weight_v";
    if (!t.count(gk)) gk = p + "parametrizations.weight.original0";
    if (!t.count(vk)) vk = p + "parametrizations.weight.original1";
    if (t.count(gk) && t.count(vk)) {
      at::Tensor g = t.at(gk).to(torch::kFloat), v = t.at(vk).to(torch::kFloat);
      ETHEAD_CHECK(v.dim() == 3 && g.numel() == v.size(2), "'", weights,
                   "': weight norm tensors of the positional convolution have shapes ", g.sizes(),
                   " and ", v.sizes());
      at::Tensor norm = v.pow(2).sum(at::IntArrayRef{0, 1}, /*keepdim=*/true).sqrt();
      t[p + "weight"] = v * (g.reshape({1, 1, -1}) / norm);
      t.erase(gk);
      t.erase(vk);
    }
    std::string cfg = config_path;
    if (cfg.empty()) {
      fs::path w(weights);
      cfg = detail::FindConfig(weights, {(w.parent_path() / w.stem()).string() + ".json",
                                         (w.parent_path() / "config.json").string()});
    }
    WavLMConfig config = WavLMConfig::FromHfJson(detail::LoadConfigFile(cfg), "'" + cfg + "'");
    WavLM model(config);
    io::StateLoad how;
    how.ignorable = WavLMIgnorable;
    io::LoadState(io::ModuleTensors(*model), t, "'" + weights + "' with config '" + cfg + "'", how);
    model->eval();
    return model;
  });
}

}  // namespace ethead::backbones
