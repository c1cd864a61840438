#include "ethead/backbones/emotion2vec.h"

#include <ATen/ATen.h>
#include <torch/types.h>
#include <torch/version.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <memory>

#include "ethead/core/error.h"
#include "ethead/io/safetensors.h"
#include "weights_util.h"

namespace ethead::backbones {

Emotion2vecConfig Emotion2vecConfig::Base() { return Emotion2vecConfig{}; }

Emotion2vecConfig Emotion2vecConfig::FromModelConf(const Json& in, const std::string& origin) {
  const Json* jp = &in;
  if (in.is_object() && in.contains("model_conf")) jp = &in.at("model_conf");
  const Json& j = *jp;
  ETHEAD_CHECK(j.is_object(), origin, ": an emotion2vec model_conf must be a mapping");
  std::string type = "emotion2vec";
  detail::Read(j, "model_type", &type, origin);
  ETHEAD_CHECK(type == "emotion2vec", origin, ": config is for model_type '", type,
               "', not 'emotion2vec' (is this the config of another model?)");
  ETHEAD_CHECK(j.contains("modalities") && j.at("modalities").contains("audio"), origin,
               ": no modalities.audio section: not an emotion2vec model_conf");
  using detail::Read;
  Emotion2vecConfig c;
  Read(j, "embed_dim", &c.embed_dim, origin);
  Read(j, "depth", &c.depth, origin);
  Read(j, "num_heads", &c.num_heads, origin);
  Read(j, "mlp_ratio", &c.mlp_ratio, origin);
  Read(j, "norm_eps", &c.norm_eps, origin);
  Read(j, "norm_affine", &c.norm_affine, origin);
  Read(j, "layer_norm_first", &c.layer_norm_first, origin);
  Read(j, "normalize", &c.normalize, origin);
  Read(j, "encoder_dropout", &c.encoder_dropout, origin);
  Read(j, "attention_dropout", &c.attention_dropout, origin);
  Read(j, "activation_dropout", &c.activation_dropout, origin);
  Read(j, "post_mlp_drop", &c.post_mlp_drop, origin);
  const Json& a = j.at("modalities").at("audio");
  const std::string ao = origin + " modalities.audio";
  Read(a, "prenet_depth", &c.prenet_depth, ao);
  Read(a, "num_extra_tokens", &c.num_extra_tokens, ao);
  Read(a, "num_alibi_heads", &c.num_alibi_heads, ao);
  Read(a, "use_alibi_encoder", &c.use_alibi_encoder, ao);
  Read(a, "learned_alibi_scale_per_layer", &c.learned_alibi_scale_per_layer, ao);
  Read(a, "feature_encoder_spec", &c.feature_encoder_spec, ao);
  Read(a, "extractor_mode", &c.extractor_mode, ao);
  Read(a, "conv_pos_width", &c.conv_pos_width, ao);
  Read(a, "conv_pos_groups", &c.conv_pos_groups, ao);
  Read(a, "conv_pos_depth", &c.conv_pos_depth, ao);
  Read(a, "conv_pos_pre_ln", &c.conv_pos_pre_ln, ao);
  Read(a, "prenet_dropout", &c.prenet_dropout, ao);
  bool learned_alibi = false;
  Read(a, "learned_alibi", &learned_alibi, ao);
  ETHEAD_CHECK(!learned_alibi, ao, ": learned_alibi = true is not supported");
  WithContext(origin, [&] { c.Validate(); });
  return c;
}

std::vector<std::tuple<int64_t, int64_t, int64_t>> Emotion2vecConfig::ConvLayers() const {
  // Grammar: term ('+' term)*, term = '[' tuple (',' tuple)* ']' ('*' int)?, tuple = '(' int ','
  // int ',' int ')'.
  std::vector<std::tuple<int64_t, int64_t, int64_t>> out;
  const std::string& s = feature_encoder_spec;
  size_t i = 0;
  auto fail = [&](const char* what) {
    ETHEAD_FAIL("feature_encoder_spec '", s, "': ", what, " at character ", i);
  };
  auto skip = [&] {
    while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  };
  auto expect = [&](char c) {
    skip();
    if (i >= s.size() || s[i] != c) fail(StrCat("expected '", c, "'").c_str());
    ++i;
  };
  auto number = [&]() -> int64_t {
    skip();
    size_t b = i;
    while (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i]))) ++i;
    if (b == i) fail("expected a number");
    return std::stoll(s.substr(b, i - b));
  };
  while (true) {
    expect('[');
    std::vector<std::tuple<int64_t, int64_t, int64_t>> term;
    while (true) {
      expect('(');
      int64_t d = number();
      expect(',');
      int64_t k = number();
      expect(',');
      int64_t st = number();
      expect(')');
      term.emplace_back(d, k, st);
      skip();
      if (i < s.size() && s[i] == ',') {
        ++i;
        continue;
      }
      break;
    }
    expect(']');
    skip();
    int64_t times = 1;
    if (i < s.size() && s[i] == '*') {
      ++i;
      times = number();
      skip();
    }
    for (int64_t r = 0; r < times; ++r) out.insert(out.end(), term.begin(), term.end());
    if (i >= s.size()) break;
    expect('+');
  }
  return out;
}

void Emotion2vecConfig::Validate() const {
  ETHEAD_CHECK(embed_dim > 0 && num_heads > 0 && embed_dim % num_heads == 0, "embed_dim ",
               embed_dim, " must be a positive multiple of num_heads ", num_heads);
  ETHEAD_CHECK(depth >= 1 && prenet_depth >= 0, "depth ", depth, " / prenet_depth ", prenet_depth,
               " out of range");
  ETHEAD_CHECK(!layer_norm_first,
               "layer_norm_first = true is not supported (the published "
               "emotion2vec models are post-LN)");
  ETHEAD_CHECK(extractor_mode == "layer_norm", "extractor_mode '", extractor_mode,
               "' is not supported (layer_norm)");
  ETHEAD_CHECK(conv_pos_depth >= 1 && embed_dim % conv_pos_groups == 0, "conv_pos_depth ",
               conv_pos_depth, " / conv_pos_groups ", conv_pos_groups, " out of range");
  ETHEAD_CHECK(!use_alibi_encoder || (num_alibi_heads >= 1 && num_alibi_heads <= num_heads),
               "num_alibi_heads ", num_alibi_heads, " must be in [1, num_heads]");
  ETHEAD_CHECK(!ConvLayers().empty(), "feature_encoder_spec has no layers");
}

int64_t Emotion2vecConfig::ReceptiveField() const {
  int64_t rf = 1, jump = 1;
  for (auto& [d, k, s] : ConvLayers()) {
    rf += (k - 1) * jump;
    jump *= s;
  }
  return rf;
}

int64_t Emotion2vecConfig::NumFrames(int64_t samples) const {
  int64_t n = samples;
  for (auto& [d, k, s] : ConvLayers()) {
    if (n < k) return 0;
    n = (n - k) / s + 1;
  }
  return n;
}

std::vector<double> AlibiSlopes(int64_t n) {
  auto pow2 = [](int64_t m) {
    double start = std::pow(2.0, -std::pow(2.0, -(std::log2(static_cast<double>(m)) - 3)));
    std::vector<double> v;
    for (int64_t i = 0; i < m; ++i) v.push_back(start * std::pow(start, static_cast<double>(i)));
    return v;
  };
  double lg = std::log2(static_cast<double>(n));
  if (lg == std::floor(lg)) return pow2(n);
  int64_t closest = int64_t{1} << static_cast<int64_t>(std::floor(lg));
  std::vector<double> out = pow2(closest);
  std::vector<double> twice = AlibiSlopes(2 * closest);
  for (int64_t i = 0; i < n - closest; ++i) out.push_back(twice[2 * i]);
  return out;
}

at::Tensor Emotion2vecOutput::utterance() const { return frames().mean(1); }

// --------------------------------------------------------------------------------- block

namespace {

// Attention with the reference's numerics: scaled scores, the bias added to
// the first heads in float32, softmax in float32. qkv: 3 x (B, H, N, D).
at::Tensor Attend(const at::Tensor& qkv, const at::Tensor& bias, int64_t b, int64_t n, int64_t c,
                  int64_t h, int64_t d, double attn_drop) {
  at::Tensor q = qkv[0] * std::pow(static_cast<double>(d), -0.5);
  at::Tensor scores = at::matmul(q, qkv[1].transpose(-2, -1));  // (B, H, N, N)
  if (bias.defined()) {
    scores = scores.to(torch::kFloat);
    const int64_t hb = bias.size(1);
    if (hb == h) {
      scores = scores + bias;
    } else {
      scores = at::cat({scores.narrow(1, 0, hb) + bias, scores.narrow(1, hb, h - hb)}, 1);
    }
  }
  at::Tensor probs = at::softmax(scores, -1, at::kFloat).to(qkv.scalar_type());
  if (attn_drop > 0) probs = at::dropout(probs, attn_drop, true);
  return at::matmul(probs, qkv[2]).transpose(1, 2).reshape({b, n, c});
}

}  // namespace

Emotion2vecBlockImpl::Emotion2vecBlockImpl(const Emotion2vecConfig& config) : config_(config) {
  const int64_t c = config.embed_dim;
  const int64_t hidden = static_cast<int64_t>(c * config.mlp_ratio);
  auto ln = [&] {
    return torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})
                                    .eps(config.norm_eps)
                                    .elementwise_affine(config.norm_affine));
  };
  norm1_ = register_module("norm1", ln());
  auto attn = std::make_shared<torch::nn::Module>();
  qkv_ = attn->register_module("qkv", torch::nn::Linear(torch::nn::LinearOptions(c, 3 * c)));
  proj_ = attn->register_module("proj", torch::nn::Linear(c, c));
  register_module("attn", attn);
  norm2_ = register_module("norm2", ln());
  auto mlp = std::make_shared<torch::nn::Module>();
  fc1_ = mlp->register_module("fc1", torch::nn::Linear(c, hidden));
  fc2_ = mlp->register_module("fc2", torch::nn::Linear(hidden, c));
  register_module("mlp", mlp);
}

at::Tensor Emotion2vecBlockImpl::forward(const at::Tensor& x, const at::Tensor& bias) {
  const int64_t b = x.size(0), n = x.size(1), c = x.size(2);
  const int64_t h = config_.num_heads, d = c / h;
  const bool train = is_training();
  auto drop = [&](const at::Tensor& y, double p) {
    return train && p > 0 ? at::dropout(y, p, true) : y;
  };
  // qkv: (B, N, 3, H, D) -> 3 x (B, H, N, D)
  at::Tensor qkv = qkv_->forward(x).view({b, n, 3, h, d}).permute({2, 0, 3, 1, 4});
  at::Tensor a;
#if TORCH_VERSION_MAJOR >= 2
  if (x.is_cuda() && (!bias.defined() || bias.size(1) == h)) {
    // Fused kernel with the ALiBi bias (in the input's dtype); CPU keeps the
    // explicit float32-score path the parity tests cover.
    c10::optional<at::Tensor> mask;
    if (bias.defined()) mask = bias.to(x.scalar_type());
    a = at::scaled_dot_product_attention(qkv[0], qkv[1], qkv[2], mask,
                                         train ? config_.attention_dropout : 0.0);
    a = a.transpose(1, 2).reshape({b, n, c});
  }
#endif
  if (!a.defined()) a = Attend(qkv, bias, b, n, c, h, d, train ? config_.attention_dropout : 0.0);
  a = drop(proj_->forward(a), config_.encoder_dropout);
  // Post-LN (layer_norm_first = false): x = norm2(r + mlp(r)), r = norm1(x + attn(x)).
  at::Tensor r = norm1_->forward(x + a);
  at::Tensor m = drop(at::gelu(fc1_->forward(r)), config_.activation_dropout);
  m = fc2_->forward(m);
  return norm2_->forward(r + drop(m, config_.post_mlp_drop));
}

// --------------------------------------------------------------------------------- model

Emotion2vecImpl::Emotion2vecImpl(const Emotion2vecConfig& config)
    : config_(config), trainable_blocks_(config.depth) {
  config_.Validate();
  const int64_t c = config.embed_dim;
  auto audio = std::make_shared<torch::nn::Module>();
  // local_encoder.conv_layers.i = Sequential(conv, dropout, Sequential(T, LN, T), GELU)
  auto local = std::make_shared<torch::nn::Module>();
  auto conv_layers = std::make_shared<torch::nn::Module>();
  int64_t in = 1, last = 1;
  int idx = 0;
  for (auto& [dim, k, s] : config.ConvLayers()) {
    auto seq = std::make_shared<torch::nn::Module>();
    auto conv = torch::nn::Conv1d(torch::nn::Conv1dOptions(in, dim, k).stride(s).bias(false));
    seq->register_module("0", conv);
    auto ln_holder = std::make_shared<torch::nn::Module>();
    auto ln = torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim}));
    ln_holder->register_module("1", ln);
    seq->register_module("2", ln_holder);
    conv_layers->register_module(std::to_string(idx++), seq);
    local_convs_.push_back(conv);
    local_norms_.push_back(ln);
    in = last = dim;
  }
  local->register_module("conv_layers", conv_layers);
  audio->register_module("local_encoder", local);

  auto pf = std::make_shared<torch::nn::Module>();
  pf_norm_ = pf->register_module("1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({last})));
  pf_linear_ = pf->register_module("2", torch::nn::Linear(last, c));
  audio->register_module("project_features", pf);

  // relative_positional_encoder = Sequential(T, block x depth, T); block = Sequential(conv, ...)
  auto rpe = std::make_shared<torch::nn::Module>();
  const int64_t k = std::max<int64_t>(3, config.conv_pos_width / config.conv_pos_depth);
  for (int64_t i = 0; i < config.conv_pos_depth; ++i) {
    auto blk = std::make_shared<torch::nn::Module>();
    auto conv = torch::nn::Conv1d(
        torch::nn::Conv1dOptions(c, c, k).padding(k / 2).groups(config.conv_pos_groups));
    blk->register_module("0", conv);
    rpe->register_module(std::to_string(i + 1), blk);
    pos_convs_.push_back(conv);
  }
  if (config.conv_pos_pre_ln) {
    // Sequential(LayerNorm, Sequential(T, blocks..., T)): keys "0." and "1.<i>.0".
    auto outer = std::make_shared<torch::nn::Module>();
    pos_pre_ln_ =
        outer->register_module("0", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
    outer->register_module("1", rpe);
    audio->register_module("relative_positional_encoder", outer);
  } else {
    audio->register_module("relative_positional_encoder", rpe);
  }

  extra_tokens_ =
      audio->register_parameter("extra_tokens", torch::zeros({1, config.num_extra_tokens, c}));
  if (config.use_alibi_encoder) {
    const int64_t layers =
        config.learned_alibi_scale_per_layer ? config.prenet_depth + config.depth : 1;
    alibi_scale_ = audio->register_parameter(
        "alibi_scale", torch::ones({layers, 1, config.num_alibi_heads, 1, 1}));
    std::vector<double> slopes = AlibiSlopes(config.num_alibi_heads);
    std::vector<float> f(slopes.begin(), slopes.end());  // the reference stores them as float32
    alibi_slopes_ = register_buffer("alibi_slopes", torch::tensor(f));
  }
  auto ctx = std::make_shared<torch::nn::Module>();
  auto ctx_blocks = std::make_shared<torch::nn::Module>();
  for (int64_t i = 0; i < config.prenet_depth; ++i) {
    context_blocks_.push_back(Emotion2vecBlock(config));
    ctx_blocks->register_module(std::to_string(i), context_blocks_.back());
  }
  ctx->register_module("blocks", ctx_blocks);
  context_norm_ = ctx->register_module(
      "norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})
                                       .eps(config.norm_eps)
                                       .elementwise_affine(config.norm_affine)));
  audio->register_module("context_encoder", ctx);
  auto encoders = std::make_shared<torch::nn::Module>();
  encoders->register_module("AUDIO", audio);
  register_module("modality_encoders", encoders);

  auto blocks = std::make_shared<torch::nn::Module>();
  for (int64_t i = 0; i < config.depth; ++i) {
    blocks_.push_back(Emotion2vecBlock(config));
    blocks->register_module(std::to_string(i), blocks_.back());
  }
  register_module("blocks", blocks);
}

at::Tensor Emotion2vecImpl::AlibiBias(int64_t frames, const at::Tensor& like) {
  // -|i - j| * slope_h, (1, H, T, T), float32 as in the reference.
  auto pos =
      torch::arange(frames, torch::TensorOptions().dtype(torch::kFloat).device(like.device()));
  at::Tensor dist = -(pos.unsqueeze(0) - pos.unsqueeze(1)).abs();
  return alibi_slopes_.to(like.device()).view({1, -1, 1, 1}) * dist.unsqueeze(0);
}

void Emotion2vecImpl::TrainOnlyLastBlocks(int64_t n) {
  ETHEAD_CHECK(n >= 0, "emotion2vec: TrainOnlyLastBlocks needs n >= 0, got ", n);
  trainable_blocks_ = std::min<int64_t>(n, config_.depth);
  const int64_t first = config_.depth - trainable_blocks_;
  const bool all = first == 0;
  for (auto& p : named_parameters(true)) {
    const std::string& name = p.key();
    bool train = all;
    if (!all && name.rfind("blocks.", 0) == 0) {
      int64_t idx = std::stoll(name.substr(7, name.find('.', 7) - 7));
      train = idx >= first;
    }
    p.value().set_requires_grad(train);
  }
}

Emotion2vecOutput Emotion2vecImpl::forward(const at::Tensor& waveform) {
  ETHEAD_CHECK(waveform.dim() == 2, "emotion2vec: expected a waveform batch (B, S), got ",
               waveform.dim(), " dimensions");
  const int64_t rf = config_.ReceptiveField();
  ETHEAD_CHECK(waveform.size(1) >= rf, "emotion2vec: audio of ", waveform.size(1),
               " samples is shorter than the receptive field of ", rf, " samples (", rf / 16.0,
               " ms at 16 kHz)");
  const bool train = is_training();
  const auto dtype = pf_linear_->weight.scalar_type();
  const int64_t first_trained = config_.depth - trainable_blocks_;
  // Everything before the first trained block runs without autograd when frozen.
  std::unique_ptr<torch::NoGradGuard> frozen;
  if (first_trained > 0) frozen = std::make_unique<torch::NoGradGuard>();

  at::Tensor x = waveform;
  if (config_.normalize) x = at::layer_norm(x.to(torch::kFloat), {x.size(1)});  // per utterance
  x = x.to(dtype).unsqueeze(1);                                                 // (B, 1, S)
  for (size_t i = 0; i < local_convs_.size(); ++i) {
    x = local_convs_[i]->forward(x);
    // Fp32LayerNorm over channels.
    at::Tensor y = x.transpose(-2, -1).to(torch::kFloat);
    const auto& ln = local_norms_[i];
    y = at::layer_norm(y, {y.size(-1)}, ln->weight.to(torch::kFloat), ln->bias.to(torch::kFloat),
                       ln->options.eps());
    x = at::gelu(y.to(dtype).transpose(-2, -1));
  }
  x = pf_linear_->forward(pf_norm_->forward(x.transpose(1, 2)));  // (B, T, C)
  const int64_t t = x.size(1);

  at::Tensor p = x;
  if (!pos_pre_ln_.is_empty()) p = pos_pre_ln_->forward(p);
  p = p.transpose(1, 2);  // (B, C, T)
  for (auto& conv : pos_convs_) {
    p = conv->forward(p);
    if (conv->options.kernel_size()->at(0) % 2 == 0) p = p.narrow(2, 0, p.size(2) - 1);
    p = at::layer_norm(p.transpose(1, 2), {p.size(1)}).transpose(1, 2);  // no affine
    p = at::gelu(p);
  }
  x = x + p.transpose(1, 2);

  at::Tensor bias;
  const int64_t e = config_.num_extra_tokens;
  if (config_.use_alibi_encoder) {
    bias = AlibiBias(t, x);
    // learned per-head scale, clamped at 0 as in the reference; (1, H, 1, 1)
    if (alibi_scale_.size(0) == 1)
      bias = bias * alibi_scale_.clamp_min(0).squeeze(0).to(torch::kFloat);
    if (e > 0) bias = at::constant_pad_nd(bias, {e, 0, e, 0}, 0.0);
  }
  if (e > 0)
    x = at::cat({extra_tokens_.to(x.scalar_type()).expand({x.size(0), e, x.size(2)}), x}, 1);

  auto scaled = [&](int64_t layer) {
    if (!bias.defined() || alibi_scale_.size(0) == 1) return bias;
    return bias * alibi_scale_[layer].clamp_min(0).to(torch::kFloat);
  };
  x = context_norm_->forward(x);
  if (train && config_.prenet_dropout > 0) x = at::dropout(x, config_.prenet_dropout, true);
  for (size_t i = 0; i < context_blocks_.size(); ++i)
    x = context_blocks_[i]->forward(x, scaled(static_cast<int64_t>(i)));

  Emotion2vecOutput out;
  out.hidden_states.reserve(blocks_.size() + 1);
  out.hidden_states.push_back(x.narrow(1, e, t));
  for (size_t i = 0; i < blocks_.size(); ++i) {
    if (static_cast<int64_t>(i) == first_trained) frozen.reset();
    x = blocks_[i]->forward(x, scaled(config_.prenet_depth + static_cast<int64_t>(i)));
    out.hidden_states.push_back(x.narrow(1, e, t));
  }
  return out;
}

// ------------------------------------------------------------------------------ loading

namespace {

bool E2vIgnorable(const std::string& k) {
  static const char* kPrefixes[] = {"modality_encoders.AUDIO.decoder.", "_ema", "ema.", "proj.",
                                    "modality_encoders.AUDIO.alibi_bias"};
  for (const char* p : kPrefixes)
    if (k.rfind(p, 0) == 0) return true;
  return false;
}

}  // namespace

Emotion2vec LoadEmotion2vec(const std::string& weights, const std::string& config_path) {
  namespace fs = std::filesystem;
  return WithContext("loading emotion2vec from '" + weights + "'", [&] {
    io::SafeTensorsFile file(weights);
    io::TensorMap t = file.GetAll();
    const std::string sig = "modality_encoders.AUDIO.extra_tokens";
    if (!t.count(sig)) {
      std::string hint;
      for (auto& [k, v] : t) {
        if (k.rfind("feature_extractor.", 0) == 0 || k.rfind("wavlm.", 0) == 0) {
          hint = " (its keys are those of a WavLM checkpoint: use the WavLM model)";
          break;
        }
      }
      ETHEAD_FAIL("'", weights, "' holds no emotion2vec weights: key '", sig, "' is absent", hint);
    }
    std::string cfg = config_path;
    if (cfg.empty()) {
      fs::path w(weights);
      const std::string stem = (w.parent_path() / w.stem()).string();
      cfg =
          detail::FindConfig(weights, {stem + ".json", (w.parent_path() / "config.json").string(),
                                       stem + ".yaml", (w.parent_path() / "config.yaml").string()});
    }
    Emotion2vecConfig config =
        Emotion2vecConfig::FromModelConf(detail::LoadConfigFile(cfg), "'" + cfg + "'");
    Emotion2vec model(config);
    detail::LoadInto(*model, t, "'" + weights + "' with config '" + cfg + "'", {"alibi_slopes"},
                     E2vIgnorable);
    model->eval();
    return model;
  });
}

}  // namespace ethead::backbones
