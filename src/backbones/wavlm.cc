#include "ethead/backbones/wavlm.h"

#include <ATen/ATen.h>
#include <torch/nn/functional/activation.h>
#include <torch/nn/functional/dropout.h>
#include <torch/types.h>
#include <torch/version.h>

#include <cmath>
#include <filesystem>

#include "ethead/core/error.h"
#include "ethead/io/safetensors.h"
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

WavLMFeatureEncoderImpl::WavLMFeatureEncoderImpl(const WavLMConfig& config) : config_(config) {
  conv_layers_ = register_module("conv_layers", torch::nn::ModuleList());
  for (size_t i = 0; i < config.conv_dim.size(); ++i) {
    auto layer = std::make_shared<torch::nn::Module>();
    int64_t in = i == 0 ? 1 : config.conv_dim[i - 1];
    auto conv =
        torch::nn::Conv1d(torch::nn::Conv1dOptions(in, config.conv_dim[i], config.conv_kernel[i])
                              .stride(config.conv_stride[i])
                              .bias(config.conv_bias));
    layer->register_module("conv", conv);
    convs_.push_back(conv);
    if (config.feat_extract_norm == "layer") {
      auto ln = torch::nn::LayerNorm(torch::nn::LayerNormOptions({config.conv_dim[i]}));
      layer->register_module("layer_norm", ln);
      layer_norms_.push_back(ln);
    } else if (i == 0) {
      auto gn = torch::nn::GroupNorm(
          torch::nn::GroupNormOptions(config.conv_dim[0], config.conv_dim[0]).affine(true));
      layer->register_module("layer_norm", gn);
      group_norms_.push_back(gn);
    }
    conv_layers_->push_back(layer);
  }
}

at::Tensor WavLMFeatureEncoderImpl::forward(const at::Tensor& waveform) {
  at::Tensor x = waveform.unsqueeze(1);  // (B, 1, S)
  for (size_t i = 0; i < convs_.size(); ++i) {
    x = convs_[i]->forward(x);
    if (!layer_norms_.empty()) {
      x = layer_norms_[i]->forward(x.transpose(-2, -1)).transpose(-2, -1);
    } else if (i == 0) {
      x = group_norms_[0]->forward(x);
    }
    x = at::gelu(x);
  }
  return x;
}

// --------------------------------------------------------------------------- attention

WavLMAttentionImpl::WavLMAttentionImpl(const WavLMConfig& config, bool has_relative_position_bias)
    : config_(config) {
  const int64_t c = config.hidden_size, h = config.num_attention_heads;
  k_proj_ = register_module("k_proj", torch::nn::Linear(c, c));
  v_proj_ = register_module("v_proj", torch::nn::Linear(c, c));
  q_proj_ = register_module("q_proj", torch::nn::Linear(c, c));
  out_proj_ = register_module("out_proj", torch::nn::Linear(c, c));
  gru_rel_pos_const_ = register_parameter("gru_rel_pos_const", torch::ones({1, h, 1, 1}));
  gru_rel_pos_linear_ = register_module("gru_rel_pos_linear", torch::nn::Linear(c / h, 8));
  if (has_relative_position_bias) {
    rel_attn_embed_ =
        register_module("rel_attn_embed", torch::nn::Embedding(config.num_buckets, h));
  }
}

at::Tensor WavLMAttentionImpl::ComputeBias(int64_t length) {
  ETHEAD_CHECK(!rel_attn_embed_.is_empty(), "WavLM: only layer 0 holds the position embedding");
  const auto dev = rel_attn_embed_->weight.device();
  auto pos = torch::arange(length, torch::TensorOptions().dtype(torch::kLong).device(dev));
  at::Tensor rel = pos.unsqueeze(0) - pos.unsqueeze(1);  // memory - context, (T, T)
  // HF's _relative_positions_bucket, step by step (float32 log as the reference).
  const int64_t half = config_.num_buckets / 2;
  at::Tensor buckets = (rel > 0).to(torch::kLong) * half;
  rel = rel.abs();
  const int64_t max_exact = half / 2;
  at::Tensor is_small = rel < max_exact;
  at::Tensor large = at::log(rel.to(torch::kFloat) / static_cast<double>(max_exact));
  large = large / std::log(static_cast<double>(config_.max_bucket_distance) / max_exact);
  large = large * static_cast<double>(half - max_exact);
  at::Tensor large_b = (large + static_cast<double>(max_exact)).to(torch::kLong);
  large_b = at::minimum(large_b, at::full_like(large_b, half - 1));
  buckets = buckets + at::where(is_small, rel, large_b);
  at::Tensor values = rel_attn_embed_->forward(buckets);  // (T, T, H)
  return values.permute({2, 0, 1}).unsqueeze(0);          // (1, H, T, T)
}

at::Tensor WavLMAttentionImpl::forward(const at::Tensor& x, at::Tensor& position_bias) {
  const int64_t b = x.size(0), t = x.size(1), c = x.size(2);
  const int64_t h = config_.num_attention_heads, d = c / h;
  if (!position_bias.defined()) position_bias = ComputeBias(t);

  // Gate of the relative position bias from the (per-head) input.
  at::Tensor gated = x.view({b, t, h, d}).permute({0, 2, 1, 3});  // (B, H, T, D)
  at::Tensor proj = gru_rel_pos_linear_->forward(gated).view({b, h, t, 2, 4}).sum(-1);
  auto gates = at::sigmoid(proj).chunk(2, -1);  // 2 x (B, H, T, 1)
  at::Tensor gate = gates[0] * (gates[1] * gru_rel_pos_const_ - 1.0) + 2.0;
  at::Tensor bias = gate * position_bias.to(x.scalar_type());  // (B, H, T, T)

  auto heads = [&](const at::Tensor& y) { return y.view({b, t, h, d}).transpose(1, 2); };
  at::Tensor q = heads(q_proj_->forward(x));
  at::Tensor k = heads(k_proj_->forward(x));
  at::Tensor v = heads(v_proj_->forward(x));
#if TORCH_VERSION_MAJOR >= 2
  if (x.is_cuda()) {
    // Fused kernel with the additive bias; CPU keeps the explicit path the
    // parity tests cover.
    const double p = is_training() ? config_.attention_dropout : 0.0;
    at::Tensor o = at::scaled_dot_product_attention(q, k, v, bias, p);
    return out_proj_->forward(o.transpose(1, 2).reshape({b, t, c}));
  }
#endif
  q = q * std::pow(static_cast<double>(d), -0.5);
  at::Tensor scores = at::baddbmm(bias.reshape({b * h, t, t}), q.reshape({b * h, t, d}),
                                  k.reshape({b * h, t, d}).transpose(1, 2));
  at::Tensor probs = at::softmax(scores, -1, at::kFloat).to(x.scalar_type());
  if (is_training() && config_.attention_dropout > 0)
    probs = at::dropout(probs, config_.attention_dropout, true);
  at::Tensor out = at::bmm(probs, v.reshape({b * h, t, d}));  // (B*H, T, D)
  out = out.view({b, h, t, d}).transpose(1, 2).reshape({b, t, c});
  return out_proj_->forward(out);
}

// ------------------------------------------------------------------------ encoder layer

WavLMEncoderLayerImpl::WavLMEncoderLayerImpl(const WavLMConfig& config,
                                             bool has_relative_position_bias)
    : config_(config) {
  const int64_t c = config.hidden_size;
  attention_ = register_module("attention", WavLMAttention(config, has_relative_position_bias));
  auto ln = [&] {
    return torch::nn::LayerNorm(torch::nn::LayerNormOptions({c}).eps(config.layer_norm_eps));
  };
  layer_norm_ = register_module("layer_norm", ln());
  auto ff = std::make_shared<torch::nn::Module>();
  intermediate_dense_ =
      ff->register_module("intermediate_dense", torch::nn::Linear(c, config.intermediate_size));
  output_dense_ =
      ff->register_module("output_dense", torch::nn::Linear(config.intermediate_size, c));
  register_module("feed_forward", ff);
  final_layer_norm_ = register_module("final_layer_norm", ln());
}

at::Tensor WavLMEncoderLayerImpl::forward(const at::Tensor& x, at::Tensor& position_bias) {
  const bool train = is_training();
  auto feed_forward = [&](const at::Tensor& y) {
    at::Tensor z = at::gelu(intermediate_dense_->forward(y));
    if (train && config_.activation_dropout > 0)
      z = at::dropout(z, config_.activation_dropout, true);
    z = output_dense_->forward(z);
    if (train && config_.hidden_dropout > 0) z = at::dropout(z, config_.hidden_dropout, true);
    return z;
  };
  auto drop = [&](const at::Tensor& y) {
    return train && config_.hidden_dropout > 0 ? at::dropout(y, config_.hidden_dropout, true) : y;
  };
  if (config_.do_stable_layer_norm) {
    at::Tensor h = x + drop(attention_->forward(layer_norm_->forward(x), position_bias));
    return h + feed_forward(final_layer_norm_->forward(h));
  }
  at::Tensor h = layer_norm_->forward(x + drop(attention_->forward(x, position_bias)));
  return final_layer_norm_->forward(h + feed_forward(h));
}

// -------------------------------------------------------------------------------- model

WavLMImpl::WavLMImpl(const WavLMConfig& config) : config_(config) {
  config_.Validate();
  const int64_t c = config.hidden_size;
  feature_extractor_ = register_module("feature_extractor", WavLMFeatureEncoder(config));
  auto fp = std::make_shared<torch::nn::Module>();
  fp_layer_norm_ = fp->register_module(
      "layer_norm",
      torch::nn::LayerNorm(
          torch::nn::LayerNormOptions({config.conv_dim.back()}).eps(config.layer_norm_eps)));
  fp_projection_ = fp->register_module("projection", torch::nn::Linear(config.conv_dim.back(), c));
  register_module("feature_projection", fp);

  auto encoder = std::make_shared<torch::nn::Module>();
  auto pos = std::make_shared<torch::nn::Module>();
  pos_conv_ = pos->register_module(
      "conv", torch::nn::Conv1d(torch::nn::Conv1dOptions(c, c, config.num_conv_pos_embeddings)
                                    .padding(config.num_conv_pos_embeddings / 2)
                                    .groups(config.num_conv_pos_embedding_groups)));
  encoder->register_module("pos_conv_embed", pos);
  enc_layer_norm_ = encoder->register_module(
      "layer_norm",
      torch::nn::LayerNorm(torch::nn::LayerNormOptions({c}).eps(config.layer_norm_eps)));
  auto layers = encoder->register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < config.num_hidden_layers; ++i) {
    layers_.push_back(WavLMEncoderLayer(config, i == 0));
    layers->push_back(layers_.back());
  }
  register_module("encoder", encoder);
}

void WavLMImpl::FreezeFeatureExtractor(bool freeze) {
  frozen_ = freeze;
  for (auto& p : feature_extractor_->parameters()) p.set_requires_grad(!freeze);
}

WavLMOutput WavLMImpl::forward(const at::Tensor& waveform) {
  ETHEAD_CHECK(waveform.dim() == 2, "WavLM: expected a waveform batch (B, S), got ", waveform.dim(),
               " dimensions");
  const int64_t rf = config_.ReceptiveField();
  ETHEAD_CHECK(waveform.size(1) >= rf, "WavLM: audio of ", waveform.size(1),
               " samples is shorter than the receptive field of ", rf, " samples (", rf / 16.0,
               " ms at 16 kHz)");
  const bool train = is_training();
  at::Tensor x = waveform.to(pos_conv_->weight.scalar_type());
  at::Tensor features;
  if (frozen_) {
    torch::NoGradGuard no_grad;
    features = feature_extractor_->forward(x);
  } else {
    features = feature_extractor_->forward(x);
  }
  features = features.transpose(1, 2);  // (B, T, C_conv)
  WavLMOutput out;
  out.extract_features = fp_layer_norm_->forward(features);
  at::Tensor h = fp_projection_->forward(out.extract_features);
  if (train && config_.feat_proj_dropout > 0) h = at::dropout(h, config_.feat_proj_dropout, true);

  // Convolutional positional embedding; an even kernel drops the last frame (SamePad).
  at::Tensor pos = pos_conv_->forward(h.transpose(1, 2));
  if (config_.num_conv_pos_embeddings % 2 == 0) pos = pos.narrow(2, 0, pos.size(2) - 1);
  h = h + at::gelu(pos).transpose(1, 2);
  if (!config_.do_stable_layer_norm) h = enc_layer_norm_->forward(h);
  if (train && config_.hidden_dropout > 0) h = at::dropout(h, config_.hidden_dropout, true);

  at::Tensor position_bias;  // computed by layer 0, shared by all layers
  out.hidden_states.reserve(layers_.size() + 1);
  for (auto& layer : layers_) {
    out.hidden_states.push_back(h);
    h = layer->forward(h, position_bias);
  }
  // transformers 5.x (the reference the fixtures come from) keeps the last
  // layer's raw output in hidden_states and applies the final pre-LN layer norm
  // only to last_hidden_state (4.x put the normed state in both).
  out.hidden_states.push_back(h);
  out.last_hidden_state = config_.do_stable_layer_norm ? enc_layer_norm_->forward(h) : h;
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
    detail::LoadInto(*model, t, "'" + weights + "' with config '" + cfg + "'", {}, WavLMIgnorable);
    model->eval();
    return model;
  });
}

}  // namespace ethead::backbones
