// The networks of MASE in the torch C++ frontend's style: the audio branch
// (16 x 16 log-Mel patches, Audio-MAE), the visual branch (tubelets,
// VideoMAE), both pre-LN ViTs (nn/vit.h) with fixed separable sin-cos
// positions, the cross-attention fusion (audio tokens attend to themselves and
// to the visual or placeholder tokens, CAV-MAE-style), DINO's projection head,
// and MaseNetwork, one student or teacher. Parameter names follow timm /
// Audio-MAE / VideoMAE (patch_embed.proj, cls_token, blocks.<i>.*, norm),
// PyTorch's TransformerDecoderLayer (fusion.layers.<i>.*) and DINO's head
// (head.mlp.<0|2|4>, head.last_layer.weight_g / weight_v).
#ifndef ETHEAD_MASE_MODULES_H_
#define ETHEAD_MASE_MODULES_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <cstdint>

#include "ethead/mase/config.h"

namespace ethead::mase {

// 1D sin-cos table (MAE's get_1d_sincos_pos_embed_from_grid): positions (L,)
// float -> (L, dim), [sin(p w_i) for i < dim/2, cos(p w_i) for i < dim/2],
// w_i = 10000^(-2i / dim); dim even.
at::Tensor SinCos1d(const at::Tensor& positions, int64_t dim);
// Separable audio positions: patch (t, f) in row-major (t, f) order gets
// [SinCos1d(t, dim/2), SinCos1d(f, dim/2)]: (time * freq, dim).
at::Tensor AudioPositions(int64_t time, int64_t freq, int64_t dim);
// Separable visual positions: tubelet (t, r, c) in row-major order gets
// [SinCos1d(t, dim/2), SinCos1d(r, dim/4), SinCos1d(c, dim/4)] (the time half
// is the audio's, so time step t of both branches shares its code):
// (time * side * side, dim).
at::Tensor VisualPositions(int64_t time, int64_t side, int64_t dim);

// Audio-MAE's patch embedding: Conv2d(1, width, patch, stride = patch) over
// the log-Mel image (time as height, frequency as width).
class AudioPatchEmbedImpl : public torch::nn::Cloneable<AudioPatchEmbedImpl> {
 public:
  explicit AudioPatchEmbedImpl(const MaseConfig& config);
  void reset() override;
  // mel (B, mel_frames, n_mels) -> (B, time_patches * freq_patches, width),
  // patches in (time, frequency) row-major order.
  at::Tensor forward(const at::Tensor& mel);

  MaseConfig config;
  torch::nn::Conv2d proj{nullptr};
};
TORCH_MODULE(AudioPatchEmbed);

// VideoMAE's tubelet embedding: Conv3d(3, width, (tubelet_frames, patch,
// patch), stride = kernel) over frames normalised with ImageNet's mean and
// standard deviation (VideoMAE's input normalisation).
class TubeletEmbedImpl : public torch::nn::Cloneable<TubeletEmbedImpl> {
 public:
  explicit TubeletEmbedImpl(const MaseConfig& config);
  void reset() override;
  // frames (B, window_frames, 3, H, W) uint8 RGB (or float in [0, 1]) ->
  // (B, time_steps * side * side, width), (time, row, column) row-major.
  at::Tensor forward(const at::Tensor& frames);

  MaseConfig config;
  torch::nn::Conv3d proj{nullptr};
  at::Tensor mean, std;  // (1, 3, 1, 1, 1) buffers
};
TORCH_MODULE(TubeletEmbed);

// The audio branch: patch embedding, the mask token in place of masked patches
// (iBOT), fixed positions, a CLS token in front, `audio.depth` ViT blocks and
// a final LayerNorm.
class AudioBranchImpl : public torch::nn::Cloneable<AudioBranchImpl> {
 public:
  explicit AudioBranchImpl(const MaseConfig& config);
  void reset() override;
  // mel (B, mel_frames, n_mels) unnormalised log-Mel; mask (B, audio_tokens)
  // bool, true = replaced by the mask token (undefined: none); padding
  // (B, audio_tokens) bool, true = padding that no token attends to
  // (undefined: none) -> (B, 1 + audio_tokens, width), the CLS token first.
  at::Tensor forward(const at::Tensor& mel, const at::Tensor& mask = {},
                     const at::Tensor& padding = {});

  MaseConfig config;
  AudioPatchEmbed patch_embed{nullptr};
  at::Tensor cls_token, mask_token;  // (1, 1, width) parameters
  at::Tensor pos_embed;              // (1, audio_tokens, width) buffer
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(AudioBranch);

// The visual branch: tubelets, fixed positions, the visible tokens only
// (VideoMAE drops masked ones), `visual.depth` ViT blocks, a final LayerNorm.
class VisualBranchImpl : public torch::nn::Cloneable<VisualBranchImpl> {
 public:
  explicit VisualBranchImpl(const MaseConfig& config);
  void reset() override;
  // frames (B, window_frames, 3, H, W); keep (B, K) int64 indices of the
  // visible tokens (undefined: all) -> (B, K or visual_tokens, width).
  at::Tensor forward(const at::Tensor& frames, const at::Tensor& keep = {});

  MaseConfig config;
  TubeletEmbed patch_embed{nullptr};
  at::Tensor pos_embed;  // (1, visual_tokens, width) buffer
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(VisualBranch);

// The fusion: `fusion.depth` pre-LN nn::TransformerDecoderLayers (self-
// attention of the audio tokens, cross-attention to the memory, MLP), then a
// LayerNorm. The memory is the visual tokens, or for a sample whose visual
// features are dropped the learnable placeholder tokens; a key padding mask
// lets one batch mix both.
class FusionImpl : public torch::nn::Cloneable<FusionImpl> {
 public:
  explicit FusionImpl(const MaseConfig& config);
  void reset() override;
  // audio (B, La, width); visual (B, Lv, width) or undefined (placeholders
  // only: the audio-only variant, the speech encoder); dropped (B,) bool,
  // true = that sample sees the placeholders instead of its visual tokens
  // (undefined: none dropped); audio_padding (B, La) bool, true = padding
  // (undefined: none) -> z (B, La, width).
  at::Tensor forward(const at::Tensor& audio, const at::Tensor& visual = {},
                     const at::Tensor& dropped = {}, const at::Tensor& audio_padding = {});

  MaseConfig config;
  torch::nn::ModuleList layers{nullptr};
  torch::nn::LayerNorm norm{nullptr};
  at::Tensor placeholder_tokens;  // (placeholders, width) parameter
};
TORCH_MODULE(Fusion);

// DINO's weight-normalised linear layer without bias: W = g v / ||v|| per
// output row (torch.nn.utils.weight_norm's weight_g (out, 1), weight_v (out, in)).
class WeightNormLinearImpl : public torch::nn::Cloneable<WeightNormLinearImpl> {
 public:
  WeightNormLinearImpl(int64_t in, int64_t out, bool fix_norm);
  void reset() override;
  at::Tensor forward(const at::Tensor& x);  // (..., in) -> (..., out)

  int64_t in, out;
  bool fix_norm;  // weight_g stays 1, not trained (DINO's norm_last_layer)
  at::Tensor weight_g, weight_v;
};
TORCH_MODULE(WeightNormLinear);

// DINO's head: MLP (Linear, GELU, ..., Linear to bottleneck_dim), L2
// normalisation, weight-normalised last layer to out_dim.
class DinoHeadImpl : public torch::nn::Cloneable<DinoHeadImpl> {
 public:
  DinoHeadImpl(int64_t in_dim, const DinoHeadConfig& config);
  void reset() override;
  at::Tensor forward(const at::Tensor& x);  // (B, in_dim) -> (B, out_dim) logits

  int64_t in_dim;
  DinoHeadConfig config;
  torch::nn::Sequential mlp{nullptr};
  WeightNormLinear last_layer{nullptr};
};
TORCH_MODULE(DinoHead);

// What one network returns.
struct MaseNetworkOutput {
  at::Tensor z;       // (B, 1 + audio_tokens, width) fused tokens, CLS first
  at::Tensor logits;  // (B, head.out_dim) head output on the fused CLS token
  at::Tensor visual;  // (B, Lv, width) visual branch output (undefined without it)
};

// One student or teacher: audio branch, visual branch (unless visual_branch is
// false), fusion, head.
class MaseNetworkImpl : public torch::nn::Cloneable<MaseNetworkImpl> {
 public:
  explicit MaseNetworkImpl(const MaseConfig& config);
  void reset() override;
  // mel (B, mel_frames, n_mels); frames (B, window_frames, 3, H, W) (ignored
  // without a visual branch); audio_mask (B, audio_tokens) bool or undefined;
  // visual_keep (B, K) int64 or undefined; dropped (B,) bool or undefined.
  MaseNetworkOutput forward(const at::Tensor& mel, const at::Tensor& frames,
                            const at::Tensor& audio_mask = {}, const at::Tensor& visual_keep = {},
                            const at::Tensor& dropped = {});

  MaseConfig config;
  AudioBranch audio{nullptr};
  VisualBranch visual{nullptr};
  Fusion fusion{nullptr};
  DinoHead head{nullptr};
};
TORCH_MODULE(MaseNetwork);

}  // namespace ethead::mase

#endif  // ETHEAD_MASE_MODULES_H_
