#include "ethead/mase/modules.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/linear.h>

#include <cmath>

#include "ethead/core/error.h"
#include "ethead/nn/transformer.h"
#include "ethead/nn/vit.h"

namespace ethead::mase {
namespace {

constexpr double kLayerNormEps = 1e-6;  // timm / MAE / VideoMAE

nn::VitBlockOptions BlockOptions(const MaseConfig& c, int64_t heads) {
  return nn::VitBlockOptions(c.width, heads).mlp_ratio(c.mlp_ratio).layer_norm_eps(kLayerNormEps);
}

torch::nn::LayerNorm Norm(int64_t width) {
  return torch::nn::LayerNorm(torch::nn::LayerNormOptions({width}).eps(kLayerNormEps));
}

// MAE initialises a patch projection like a Linear over the flattened kernel.
void XavierFlat(const at::Tensor& w) {
  c10::NoGradGuard no_grad;
  at::Tensor flat = at::empty({w.size(0), w.numel() / w.size(0)}, w.options());
  torch::nn::init::xavier_uniform_(flat);
  w.copy_(flat.view(w.sizes()));
}

at::Tensor RunBlocks(const torch::nn::ModuleList& blocks, at::Tensor x, const at::Tensor& padding) {
  for (const auto& b : *blocks) x = b->as<nn::VitBlockImpl>()->forward(x, padding);
  return x;
}

}  // namespace

at::Tensor SinCos1d(const at::Tensor& positions, int64_t dim) {
  ETHEAD_CHECK(dim > 0 && dim % 2 == 0, "sin-cos table: dim must be even, got ", dim);
  const auto opts = at::TensorOptions().dtype(at::kDouble);
  at::Tensor omega = at::arange(dim / 2, opts) / double(dim / 2);
  omega = at::pow(10000.0, -omega);
  at::Tensor out = positions.to(at::kDouble).reshape({-1, 1}) * omega.reshape({1, -1});
  return at::cat({at::sin(out), at::cos(out)}, 1).to(at::kFloat);
}

at::Tensor AudioPositions(int64_t time, int64_t freq, int64_t dim) {
  const auto opts = at::TensorOptions().dtype(at::kDouble);
  at::Tensor t = at::arange(time, opts).repeat_interleave(freq);  // row-major (t, f)
  at::Tensor f = at::arange(freq, opts).repeat(time);
  return at::cat({SinCos1d(t, dim / 2), SinCos1d(f, dim / 2)}, 1);
}

at::Tensor VisualPositions(int64_t time, int64_t side, int64_t dim) {
  const auto opts = at::TensorOptions().dtype(at::kDouble);
  at::Tensor t = at::arange(time, opts).repeat_interleave(side * side);
  at::Tensor r = at::arange(side, opts).repeat_interleave(side).repeat(time);
  at::Tensor c = at::arange(side, opts).repeat(time * side);
  return at::cat({SinCos1d(t, dim / 2), SinCos1d(r, dim / 4), SinCos1d(c, dim / 4)}, 1);
}

AudioPatchEmbedImpl::AudioPatchEmbedImpl(const MaseConfig& c) : config(c) { reset(); }

void AudioPatchEmbedImpl::reset() {
  const auto& a = config.audio;
  proj = register_module(
      "proj",
      torch::nn::Conv2d(torch::nn::Conv2dOptions(1, config.width, {a.patch_time, a.patch_freq})
                            .stride({a.patch_time, a.patch_freq})));
  XavierFlat(proj->weight);
  torch::nn::init::zeros_(proj->bias);
}

at::Tensor AudioPatchEmbedImpl::forward(const at::Tensor& mel) {
  ETHEAD_CHECK(
      mel.dim() == 3 && mel.size(1) == config.MelFrames() && mel.size(2) == config.audio.mel.n_mels,
      "mase audio: log-Mel must be (B, ", config.MelFrames(), ", ", config.audio.mel.n_mels,
      "), got ", mel.sizes());
  // The stride-equals-kernel convolution as one matrix product over the
  // flattened 16 x 16 patches, row-major (time patch, frequency patch): the
  // convolution's result, without cuDNN's slow path for such kernels.
  const auto& a = config.audio;
  const int64_t b = mel.size(0), tp = config.TimePatches(), fp = config.FreqPatches();
  at::Tensor patches = mel.narrow(1, 0, tp * a.patch_time)
                           .narrow(2, 0, fp * a.patch_freq)
                           .reshape({b, tp, a.patch_time, fp, a.patch_freq})
                           .permute({0, 1, 3, 2, 4})
                           .reshape({b, tp * fp, a.patch_time * a.patch_freq});
  return at::linear(patches, proj->weight.flatten(1), proj->bias);  // (B, Tp * Fp, width)
}

TubeletEmbedImpl::TubeletEmbedImpl(const MaseConfig& c) : config(c) { reset(); }

void TubeletEmbedImpl::reset() {
  const auto& v = config.visual;
  proj = register_module(
      "proj", torch::nn::Conv3d(torch::nn::Conv3dOptions(
                                    3, config.width, {v.tubelet_frames, v.patch_size, v.patch_size})
                                    .stride({v.tubelet_frames, v.patch_size, v.patch_size})));
  XavierFlat(proj->weight);
  torch::nn::init::zeros_(proj->bias);
  mean = register_buffer("mean", at::tensor({0.485f, 0.456f, 0.406f}).view({1, 3, 1, 1, 1}));
  std = register_buffer("std", at::tensor({0.229f, 0.224f, 0.225f}).view({1, 3, 1, 1, 1}));
}

at::Tensor TubeletEmbedImpl::forward(const at::Tensor& frames) {
  const int64_t s = config.visual.image_size;
  ETHEAD_CHECK(frames.dim() == 5 && frames.size(1) == config.window_frames && frames.size(2) == 3 &&
                   frames.size(3) == s && frames.size(4) == s,
               "mase visual: frames must be (B, ", config.window_frames, ", 3, ", s, ", ", s,
               "), got ", frames.sizes());
  // The stride-equals-kernel Conv3d as one matrix product over the flattened
  // tubelets (channel, frame, row, column: the kernel's order), tokens
  // row-major (time, row, column) as the convolution's output flattens.
  // cuDNN runs this Conv3d as an implicit-GEMM fallback: 9 ms for a batch of
  // 64 on an H200, against well under 1 ms for the product.
  const auto& v = config.visual;
  const int64_t b = frames.size(0), tt = config.VisualTimeSteps(), side = config.VisualSide();
  at::Tensor x = frames.scalar_type() == at::kByte ? frames.to(proj->weight.scalar_type()) / 255.0
                                                   : frames.to(proj->weight.scalar_type());
  x = (x - mean.view({1, 1, 3, 1, 1})) / std.view({1, 1, 3, 1, 1});  // (B, T, 3, H, W)
  x = x.narrow(1, 0, tt * v.tubelet_frames)
          .narrow(3, 0, side * v.patch_size)
          .narrow(4, 0, side * v.patch_size)
          .reshape({b, tt, v.tubelet_frames, 3, side, v.patch_size, side, v.patch_size})
          .permute({0, 1, 4, 6, 3, 2, 5, 7})  // (B, T', H', W', 3, t, h, w)
          .reshape({b, tt * side * side, 3 * v.tubelet_frames * v.patch_size * v.patch_size});
  return at::linear(x, proj->weight.flatten(1), proj->bias);
}

AudioBranchImpl::AudioBranchImpl(const MaseConfig& c) : config(c) { reset(); }

void AudioBranchImpl::reset() {
  const int64_t w = config.width;
  patch_embed = register_module("patch_embed", AudioPatchEmbed(config));
  cls_token = register_parameter("cls_token", at::zeros({1, 1, w}));
  mask_token = register_parameter("mask_token", at::zeros({1, 1, w}));
  torch::nn::init::normal_(cls_token, 0.0, 0.02);
  torch::nn::init::normal_(mask_token, 0.0, 0.02);
  pos_embed = register_buffer(
      "pos_embed", AudioPositions(config.TimePatches(), config.FreqPatches(), w).unsqueeze(0));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < config.audio.depth; ++i)
    blocks->push_back(nn::VitBlock(BlockOptions(config, config.audio.heads)));
  norm = register_module("norm", Norm(w));
}

at::Tensor AudioBranchImpl::forward(const at::Tensor& mel, const at::Tensor& mask,
                                    const at::Tensor& padding) {
  at::Tensor m = mel.to(cls_token.scalar_type());
  if (config.audio.mel_mean) m = (m - *config.audio.mel_mean) / (2.0 * *config.audio.mel_std);
  at::Tensor x = patch_embed(m);  // (B, N, width)
  const int64_t b = x.size(0), n = x.size(1);
  if (mask.defined()) {
    ETHEAD_CHECK(mask.dim() == 2 && mask.size(0) == b && mask.size(1) == n,
                 "mase audio: mask must be (", b, ", ", n, "), got ", mask.sizes());
    x = at::where(mask.unsqueeze(-1), mask_token.to(x.scalar_type()), x);
  }
  x = at::cat({cls_token.expand({b, 1, -1}), x + pos_embed}, 1);
  at::Tensor pad;
  if (padding.defined()) {
    ETHEAD_CHECK(padding.dim() == 2 && padding.size(0) == b && padding.size(1) == n,
                 "mase audio: padding must be (", b, ", ", n, "), got ", padding.sizes());
    pad = at::cat({at::zeros({b, 1}, padding.options()), padding}, 1);
  }
  return norm(RunBlocks(blocks, x, pad));
}

VisualBranchImpl::VisualBranchImpl(const MaseConfig& c) : config(c) { reset(); }

void VisualBranchImpl::reset() {
  patch_embed = register_module("patch_embed", TubeletEmbed(config));
  pos_embed = register_buffer(
      "pos_embed",
      VisualPositions(config.VisualTimeSteps(), config.VisualSide(), config.width).unsqueeze(0));
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < config.visual.depth; ++i)
    blocks->push_back(nn::VitBlock(BlockOptions(config, config.visual.heads)));
  norm = register_module("norm", Norm(config.width));
}

at::Tensor VisualBranchImpl::forward(const at::Tensor& frames, const at::Tensor& keep) {
  at::Tensor x = patch_embed(frames) + pos_embed;
  if (keep.defined()) {
    ETHEAD_CHECK(keep.dim() == 2 && keep.size(0) == x.size(0),
                 "mase visual: keep must be (B, K) indices, got ", keep.sizes());
    x = at::gather(x, 1, keep.unsqueeze(-1).expand({-1, -1, x.size(2)}));
  }
  return norm(RunBlocks(blocks, x, {}));
}

FusionImpl::FusionImpl(const MaseConfig& c) : config(c) { reset(); }

void FusionImpl::reset() {
  const int64_t w = config.width;
  auto layer = nn::TransformerDecoderLayerOptions(w, config.fusion.heads)
                   .dim_feedforward(static_cast<int64_t>(std::llround(config.mlp_ratio * w)))
                   .dropout(0.0)
                   .activation("gelu")
                   .norm_first(true)
                   .layer_norm_eps(kLayerNormEps);
  layers = register_module("layers", torch::nn::ModuleList());
  for (int64_t i = 0; i < config.fusion.depth; ++i)
    layers->push_back(nn::TransformerDecoderLayer(layer));
  norm = register_module("norm", Norm(w));
  placeholder_tokens =
      register_parameter("placeholder_tokens", at::zeros({config.PlaceholderTokens(), w}));
  torch::nn::init::normal_(placeholder_tokens, 0.0, 0.02);
}

at::Tensor FusionImpl::forward(const at::Tensor& audio, const at::Tensor& visual,
                               const at::Tensor& dropped, const at::Tensor& audio_padding) {
  const int64_t b = audio.size(0);
  at::Tensor holders = placeholder_tokens.to(audio.scalar_type()).unsqueeze(0).expand({b, -1, -1});
  at::Tensor memory, memory_pad;
  if (!visual.defined()) {
    memory = holders;
  } else if (!dropped.defined()) {
    memory = visual;
  } else {
    ETHEAD_CHECK(dropped.dim() == 1 && dropped.size(0) == b, "mase fusion: dropped must be (", b,
                 "), got ", dropped.sizes());
    memory = at::cat({visual, holders}, 1);
    at::Tensor d = dropped.to(at::kBool).unsqueeze(1);
    memory_pad =
        at::cat({d.expand({b, visual.size(1)}), d.logical_not().expand({b, holders.size(1)})}, 1);
  }
  at::Tensor x = audio;
  for (const auto& l : *layers) {
    x = l->as<nn::TransformerDecoderLayerImpl>()->forward(x, memory, {}, {}, audio_padding,
                                                          memory_pad);
  }
  return norm(x);
}

WeightNormLinearImpl::WeightNormLinearImpl(int64_t in_, int64_t out_, bool fix)
    : in(in_), out(out_), fix_norm(fix) {
  reset();
}

void WeightNormLinearImpl::reset() {
  // v starts as nn.Linear's default initialisation (DINO wraps a fresh Linear).
  torch::nn::Linear init(torch::nn::LinearOptions(in, out).bias(false));
  weight_v = register_parameter("weight_v", init->weight.detach().clone());
  weight_g = register_parameter("weight_g", at::ones({out, 1}), /*requires_grad=*/!fix_norm);
}

at::Tensor WeightNormLinearImpl::forward(const at::Tensor& x) {
  at::Tensor w = weight_v * (weight_g / weight_v.norm(2, {1}, /*keepdim=*/true));
  return at::linear(x, w.to(x.scalar_type()));
}

DinoHeadImpl::DinoHeadImpl(int64_t in_dim_, const DinoHeadConfig& c) : in_dim(in_dim_), config(c) {
  reset();
}

void DinoHeadImpl::reset() {
  mlp = register_module("mlp", torch::nn::Sequential());
  auto linear = [](int64_t i, int64_t o) {
    torch::nn::Linear l(i, o);
    torch::nn::init::normal_(l->weight, 0.0, 0.02);  // DINO's trunc_normal_(std=.02)
    torch::nn::init::zeros_(l->bias);
    return l;
  };
  if (config.layers == 1) {
    mlp->push_back(linear(in_dim, config.bottleneck_dim));
  } else {
    mlp->push_back(linear(in_dim, config.hidden_dim));
    mlp->push_back(torch::nn::GELU());
    for (int64_t i = 0; i + 2 < config.layers; ++i) {
      mlp->push_back(linear(config.hidden_dim, config.hidden_dim));
      mlp->push_back(torch::nn::GELU());
    }
    mlp->push_back(linear(config.hidden_dim, config.bottleneck_dim));
  }
  last_layer = register_module("last_layer", WeightNormLinear(config.bottleneck_dim, config.out_dim,
                                                              config.norm_last_layer));
}

at::Tensor DinoHeadImpl::forward(const at::Tensor& x) {
  at::Tensor h = mlp->forward(x);
  h = h / h.norm(2, {-1}, true).clamp_min(1e-12);  // F.normalize(p=2, eps=1e-12)
  return last_layer(h);
}

MaseNetworkImpl::MaseNetworkImpl(const MaseConfig& c) : config(c) { reset(); }

void MaseNetworkImpl::reset() {
  config.Validate();
  audio = register_module("audio", AudioBranch(config));
  if (config.visual_branch) visual = register_module("visual", VisualBranch(config));
  fusion = register_module("fusion", Fusion(config));
  head = register_module("head", DinoHead(config.width, config.head));
}

MaseNetworkOutput MaseNetworkImpl::forward(const at::Tensor& mel, const at::Tensor& frames,
                                           const at::Tensor& audio_mask,
                                           const at::Tensor& visual_keep,
                                           const at::Tensor& dropped) {
  MaseNetworkOutput out;
  at::Tensor a = audio(mel, audio_mask);
  if (config.visual_branch) out.visual = visual(frames, visual_keep);
  out.z = fusion(a, out.visual, config.visual_branch ? dropped : at::Tensor());
  out.logits = head(out.z.select(1, 0));
  return out;
}

}  // namespace ethead::mase
