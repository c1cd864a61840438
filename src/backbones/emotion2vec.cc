#include "ethead/backbones/emotion2vec.h"

#include <ATen/ATen.h>
#include <torch/types.h>
#include <torch/version.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <memory>
#include <utility>

#include "ethead/core/error.h"
#include "ethead/io/safetensors.h"
#include "ethead/io/state_dict.h"
#include "ethead/nn/linear.h"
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

// The (dim, kernel, stride) of local conv layer `layer_id` and its input channels.
std::tuple<int64_t, int64_t, int64_t, int64_t> ConvLayerShape(const Emotion2vecConfig& c,
                                                              int64_t layer_id) {
  const auto layers = c.ConvLayers();
  ETHEAD_CHECK(layer_id >= 0 && layer_id < static_cast<int64_t>(layers.size()),
               "emotion2vec: conv layer ", layer_id, " of ", layers.size());
  const auto [dim, k, s] = layers[layer_id];
  const int64_t in = layer_id == 0 ? 1 : std::get<0>(layers[layer_id - 1]);
  return {in, dim, k, s};
}

torch::nn::LayerNorm BlockNorm(const Emotion2vecConfig& c) {
  return torch::nn::LayerNorm(
      torch::nn::LayerNormOptions({c.embed_dim}).eps(c.norm_eps).elementwise_affine(c.norm_affine));
}

}  // namespace

Emotion2vecAttentionImpl::Emotion2vecAttentionImpl(Emotion2vecConfig o) : options(std::move(o)) {
  reset();
}

void Emotion2vecAttentionImpl::reset() {
  const int64_t c = options.embed_dim;
  qkv = register_module("qkv", torch::nn::Linear(torch::nn::LinearOptions(c, 3 * c)));
  proj = register_module("proj", torch::nn::Linear(c, c));
}

at::Tensor Emotion2vecAttentionImpl::forward(const at::Tensor& x, const at::Tensor& bias) {
  const int64_t b = x.size(0), n = x.size(1), c = x.size(2);
  const int64_t h = options.num_heads, d = c / h;
  const bool train = is_training();
  // qkv: (B, N, 3, H, D) -> 3 x (B, H, N, D)
  at::Tensor qkv_heads = nn::Linear(qkv, x).view({b, n, 3, h, d}).permute({2, 0, 3, 1, 4});
  at::Tensor a;
#if TORCH_VERSION_MAJOR >= 2
  if (x.is_cuda() && (!bias.defined() || bias.size(1) == h)) {
    // Fused kernel with the ALiBi bias (in the input's dtype); CPU keeps the
    // explicit float32-score path the parity tests cover.
    c10::optional<at::Tensor> mask;
    if (bias.defined()) mask = bias.to(x.scalar_type());
    a = at::scaled_dot_product_attention(qkv_heads[0], qkv_heads[1], qkv_heads[2], mask,
                                         train ? options.attention_dropout : 0.0);
    a = a.transpose(1, 2).reshape({b, n, c});
  }
#endif
  if (!a.defined())
    a = Attend(qkv_heads, bias, b, n, c, h, d, train ? options.attention_dropout : 0.0);
  return nn::Linear(proj, a);
}

Emotion2vecMlpImpl::Emotion2vecMlpImpl(Emotion2vecConfig o) : options(std::move(o)) { reset(); }

void Emotion2vecMlpImpl::reset() {
  const int64_t c = options.embed_dim;
  const int64_t hidden = static_cast<int64_t>(c * options.mlp_ratio);
  fc1 = register_module("fc1", torch::nn::Linear(c, hidden));
  fc2 = register_module("fc2", torch::nn::Linear(hidden, c));
}

at::Tensor Emotion2vecMlpImpl::forward(const at::Tensor& x) {
  at::Tensor m = at::gelu(nn::Linear(fc1, x));
  if (is_training() && options.activation_dropout > 0)
    m = at::dropout(m, options.activation_dropout, true);
  return nn::Linear(fc2, m);
}

Emotion2vecBlockImpl::Emotion2vecBlockImpl(Emotion2vecConfig o) : options(std::move(o)) { reset(); }

void Emotion2vecBlockImpl::reset() {
  norm1 = register_module("norm1", BlockNorm(options));
  attn = register_module("attn", Emotion2vecAttention(options));
  norm2 = register_module("norm2", BlockNorm(options));
  mlp = register_module("mlp", Emotion2vecMlp(options));
}

at::Tensor Emotion2vecBlockImpl::forward(const at::Tensor& x, const at::Tensor& bias) {
  const bool train = is_training();
  auto drop = [&](const at::Tensor& y, double p) {
    return train && p > 0 ? at::dropout(y, p, true) : y;
  };
  at::Tensor a = drop(attn->forward(x, bias), options.encoder_dropout);
  // Post-LN (layer_norm_first = false): x = norm2(r + mlp(r)), r = norm1(x + attn(x)).
  at::Tensor r = norm1->forward(x + a);
  at::Tensor m = mlp->forward(r);
  return norm2->forward(r + drop(m, options.post_mlp_drop));
}

// ------------------------------------------------------------------------- audio encoder

Emotion2vecConvNormImpl::Emotion2vecConvNormImpl(Emotion2vecConfig o, int64_t id)
    : options(std::move(o)), layer_id(id) {
  reset();
}

void Emotion2vecConvNormImpl::reset() {
  const int64_t dim = std::get<1>(ConvLayerShape(options, layer_id));
  layer_norm = register_module("1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({dim})));
}

Emotion2vecConvLayerImpl::Emotion2vecConvLayerImpl(Emotion2vecConfig o, int64_t id)
    : options(std::move(o)), layer_id(id) {
  reset();
}

void Emotion2vecConvLayerImpl::reset() {
  const auto [in, dim, k, s] = ConvLayerShape(options, layer_id);
  conv = register_module(
      "0", torch::nn::Conv1d(torch::nn::Conv1dOptions(in, dim, k).stride(s).bias(false)));
  norm = register_module("2", Emotion2vecConvNorm(options, layer_id));
}

Emotion2vecLocalEncoderImpl::Emotion2vecLocalEncoderImpl(Emotion2vecConfig o)
    : options(std::move(o)) {
  reset();
}

void Emotion2vecLocalEncoderImpl::reset() {
  conv_layers = register_module("conv_layers", torch::nn::ModuleList());
  const int64_t n = static_cast<int64_t>(options.ConvLayers().size());
  for (int64_t i = 0; i < n; ++i) conv_layers->push_back(Emotion2vecConvLayer(options, i));
}

Emotion2vecProjectFeaturesImpl::Emotion2vecProjectFeaturesImpl(Emotion2vecConfig o)
    : options(std::move(o)) {
  reset();
}

void Emotion2vecProjectFeaturesImpl::reset() {
  const int64_t last = std::get<0>(options.ConvLayers().back());
  layer_norm = register_module("1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({last})));
  linear = register_module("2", torch::nn::Linear(last, options.embed_dim));
}

Emotion2vecPositionalConvImpl::Emotion2vecPositionalConvImpl(Emotion2vecConfig o)
    : options(std::move(o)) {
  reset();
}

void Emotion2vecPositionalConvImpl::reset() {
  const int64_t c = options.embed_dim;
  const int64_t k = std::max<int64_t>(3, options.conv_pos_width / options.conv_pos_depth);
  conv = register_module(
      "0", torch::nn::Conv1d(
               torch::nn::Conv1dOptions(c, c, k).padding(k / 2).groups(options.conv_pos_groups)));
}

at::Tensor Emotion2vecPositionalConvImpl::forward(const at::Tensor& x) {
  at::Tensor p = conv->forward(x);
  if (conv->options.kernel_size()->at(0) % 2 == 0) p = p.narrow(2, 0, p.size(2) - 1);
  p = at::layer_norm(p.transpose(1, 2), {p.size(1)}).transpose(1, 2);  // no affine
  return at::gelu(p);
}

Emotion2vecPositionalEncoderImpl::Emotion2vecPositionalEncoderImpl(Emotion2vecConfig o)
    : options(std::move(o)) {
  reset();
}

void Emotion2vecPositionalEncoderImpl::reset() {
  blocks.clear();  // clone() runs reset() on a copy of this module
  if (options.conv_pos_pre_ln) {
    // Sequential(LayerNorm, Sequential(T, blocks..., T)): keys "0." and "1.<i>.0".
    Emotion2vecConfig without = options;
    without.conv_pos_pre_ln = false;
    pre_ln = register_module(
        "0", torch::nn::LayerNorm(torch::nn::LayerNormOptions({options.embed_dim})));
    inner = register_module("1", std::make_shared<Emotion2vecPositionalEncoderImpl>(without));
    return;
  }
  for (int64_t i = 0; i < options.conv_pos_depth; ++i)
    blocks.push_back(register_module(std::to_string(i + 1), Emotion2vecPositionalConv(options)));
}

at::Tensor Emotion2vecPositionalEncoderImpl::forward(const at::Tensor& x) {
  if (inner) return inner->forward(pre_ln->forward(x));
  at::Tensor p = x.transpose(1, 2);  // (B, C, T)
  for (auto& block : blocks) p = block->forward(p);
  return p.transpose(1, 2);
}

Emotion2vecContextEncoderImpl::Emotion2vecContextEncoderImpl(Emotion2vecConfig o)
    : options(std::move(o)) {
  reset();
}

void Emotion2vecContextEncoderImpl::reset() {
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < options.prenet_depth; ++i) blocks->push_back(Emotion2vecBlock(options));
  norm = register_module("norm", BlockNorm(options));
}

Emotion2vecAudioEncoderImpl::Emotion2vecAudioEncoderImpl(Emotion2vecConfig o)
    : options(std::move(o)) {
  reset();
}

void Emotion2vecAudioEncoderImpl::reset() {
  const int64_t c = options.embed_dim;
  local_encoder = register_module("local_encoder", Emotion2vecLocalEncoder(options));
  project_features = register_module("project_features", Emotion2vecProjectFeatures(options));
  relative_positional_encoder =
      register_module("relative_positional_encoder", Emotion2vecPositionalEncoder(options));
  extra_tokens = register_parameter("extra_tokens", torch::zeros({1, options.num_extra_tokens, c}));
  if (options.use_alibi_encoder) {
    const int64_t layers =
        options.learned_alibi_scale_per_layer ? options.prenet_depth + options.depth : 1;
    alibi_scale =
        register_parameter("alibi_scale", torch::ones({layers, 1, options.num_alibi_heads, 1, 1}));
  }
  context_encoder = register_module("context_encoder", Emotion2vecContextEncoder(options));
}

// --------------------------------------------------------------------------------- model

Emotion2vecImpl::Emotion2vecImpl(Emotion2vecConfig o) : options(std::move(o)) { reset(); }

void Emotion2vecImpl::reset() {
  options.Validate();
  trainable_blocks_ = options.depth;
  auto audio = Emotion2vecAudioEncoder(options);
  if (options.use_alibi_encoder) {
    std::vector<double> slopes = AlibiSlopes(options.num_alibi_heads);
    std::vector<float> f(slopes.begin(), slopes.end());  // the reference stores them as float32
    alibi_slopes = register_buffer("alibi_slopes", torch::tensor(f));
  }
  modality_encoders = register_module(
      "modality_encoders",
      torch::nn::ModuleDict(
          std::vector<std::pair<std::string, std::shared_ptr<Module>>>{{"AUDIO", audio.ptr()}}));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < options.depth; ++i) blocks->push_back(Emotion2vecBlock(options));
}

Emotion2vecAudioEncoderImpl& Emotion2vecImpl::audio_encoder() {
  return modality_encoders->at<Emotion2vecAudioEncoderImpl>("AUDIO");
}

at::Tensor Emotion2vecImpl::AlibiBias(int64_t frames, const at::Tensor& like) {
  // -|i - j| * slope_h, (1, H, T, T), float32 as in the reference.
  auto pos =
      torch::arange(frames, torch::TensorOptions().dtype(torch::kFloat).device(like.device()));
  at::Tensor dist = -(pos.unsqueeze(0) - pos.unsqueeze(1)).abs();
  return alibi_slopes.to(like.device()).view({1, -1, 1, 1}) * dist.unsqueeze(0);
}

void Emotion2vecImpl::TrainOnlyLastBlocks(int64_t n) {
  ETHEAD_CHECK(n >= 0, "emotion2vec: TrainOnlyLastBlocks needs n >= 0, got ", n);
  trainable_blocks_ = std::min<int64_t>(n, options.depth);
  const int64_t first = options.depth - trainable_blocks_;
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
  const int64_t rf = options.ReceptiveField();
  ETHEAD_CHECK(waveform.size(1) >= rf, "emotion2vec: audio of ", waveform.size(1),
               " samples is shorter than the receptive field of ", rf, " samples (", rf / 16.0,
               " ms at 16 kHz)");
  Emotion2vecAudioEncoderImpl& audio = audio_encoder();
  const bool train = is_training();
  const auto dtype = audio.project_features->linear->weight.scalar_type();
  const int64_t first_trained = options.depth - trainable_blocks_;
  // Everything before the first trained block runs without autograd when frozen.
  std::unique_ptr<torch::NoGradGuard> frozen;
  if (first_trained > 0) frozen = std::make_unique<torch::NoGradGuard>();

  at::Tensor x = waveform;
  if (options.normalize) x = at::layer_norm(x.to(torch::kFloat), {x.size(1)});  // per utterance
  x = x.to(dtype).unsqueeze(1);                                                 // (B, 1, S)
  for (const auto& module : *audio.local_encoder->conv_layers) {
    auto* layer = module->as<Emotion2vecConvLayerImpl>();
    x = layer->conv->forward(x);
    // Fp32LayerNorm over channels.
    at::Tensor y = x.transpose(-2, -1).to(torch::kFloat);
    const auto& ln = layer->norm->layer_norm;
    y = at::layer_norm(y, {y.size(-1)}, ln->weight.to(torch::kFloat), ln->bias.to(torch::kFloat),
                       ln->options.eps());
    x = at::gelu(y.to(dtype).transpose(-2, -1));
  }
  auto& pf = audio.project_features;
  x = pf->linear->forward(pf->layer_norm->forward(x.transpose(1, 2)));  // (B, T, C)
  const int64_t t = x.size(1);
  x = x + audio.relative_positional_encoder->forward(x);

  at::Tensor bias;
  const int64_t e = options.num_extra_tokens;
  const at::Tensor& alibi_scale = audio.alibi_scale;
  if (options.use_alibi_encoder) {
    bias = AlibiBias(t, x);
    // learned per-head scale, clamped at 0 as in the reference; (1, H, 1, 1)
    if (alibi_scale.size(0) == 1)
      bias = bias * alibi_scale.clamp_min(0).squeeze(0).to(torch::kFloat);
    if (e > 0) bias = at::constant_pad_nd(bias, {e, 0, e, 0}, 0.0);
  }
  if (e > 0)
    x = at::cat({audio.extra_tokens.to(x.scalar_type()).expand({x.size(0), e, x.size(2)}), x}, 1);

  auto scaled = [&](int64_t layer) {
    if (!bias.defined() || alibi_scale.size(0) == 1) return bias;
    return bias * alibi_scale[layer].clamp_min(0).to(torch::kFloat);
  };
  auto& context = audio.context_encoder;
  x = context->norm->forward(x);
  if (train && options.prenet_dropout > 0) x = at::dropout(x, options.prenet_dropout, true);
  for (size_t i = 0; i < context->blocks->size(); ++i)
    x = context->blocks[i]->as<Emotion2vecBlockImpl>()->forward(x, scaled(static_cast<int64_t>(i)));

  Emotion2vecOutput out;
  out.hidden_states.reserve(blocks->size() + 1);
  out.hidden_states.push_back(x.narrow(1, e, t));
  for (size_t i = 0; i < blocks->size(); ++i) {
    if (static_cast<int64_t>(i) == first_trained) frozen.reset();
    x = blocks[i]->as<Emotion2vecBlockImpl>()->forward(
        x, scaled(options.prenet_depth + static_cast<int64_t>(i)));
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
    io::StateLoad how;
    how.ignorable = E2vIgnorable;
    io::LoadState(io::ModuleTensors(*model, "", {"alibi_slopes"}), t,
                  "'" + weights + "' with config '" + cfg + "'", how);
    model->eval();
    return model;
  });
}

}  // namespace ethead::backbones
