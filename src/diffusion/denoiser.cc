#include "ethead/diffusion/denoiser.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <tuple>

#include "ethead/core/error.h"
#include "ethead/nn/linear.h"

namespace ethead::diffusion {

void DenoiserConfig::Validate() const {
  for (auto [name, v] :
       std::vector<std::pair<const char*, int64_t>>{{"motion_dim", motion_dim},
                                                    {"content_dim", content_dim},
                                                    {"shape_dim", shape_dim},
                                                    {"width", width},
                                                    {"layers", layers},
                                                    {"heads", heads},
                                                    {"ff_mult", ff_mult},
                                                    {"window", window},
                                                    {"num_timesteps", num_timesteps}})
    ETHEAD_CHECK(v > 0, "config key '", name, "' must be positive, got ", v);
  ETHEAD_CHECK(prefix >= 0, "config key 'prefix' must be >= 0, got ", prefix);
  ETHEAD_CHECK(cond_motion_dim >= 0 && enhancement_dim >= 0 && emotion_dim >= 0,
               "config keys 'cond_motion_dim', 'emotion_dim' and 'enhancement_dim' must be >= 0");
  ETHEAD_CHECK(enhancement_dim == 0 || emotion_dim > 0, "config key 'enhancement_dim' (",
               enhancement_dim, ") needs emotion features to modulate ('emotion_dim' is 0)");
  ETHEAD_CHECK(width % heads == 0 && width % 2 == 0, "config key 'width' (", width,
               ") must be even and a multiple of 'heads' (", heads, ")");
  ETHEAD_CHECK(dropout >= 0 && dropout < 1, "config key 'dropout' must be in [0, 1), got ",
               dropout);
}

DenoiserImpl::DenoiserImpl(DenoiserConfig c) : config(std::move(c)) { reset(); }

void DenoiserImpl::reset() {
  config.Validate();
  const int64_t e = config.width, l = config.frames();
  motion_proj = register_module("motion_proj", torch::nn::Linear(config.motion_dim, e));
  shape_proj = register_module("shape_proj", torch::nn::Linear(config.shape_dim, e));
  content_proj = register_module("content_proj", torch::nn::Linear(config.content_dim, e));
  if (config.cond_motion_dim > 0)
    cond_proj = register_module("cond_proj", torch::nn::Linear(config.cond_motion_dim, e));
  time_embed = register_module(
      "time_embed", nn::TimestepEmbedding(nn::TimestepEmbeddingOptions(config.num_timesteps, e)));
  pos_embed = register_parameter("pos_embed", at::randn({1, l, e}) * 0.02);
  start_motion =
      register_parameter("start_motion", at::randn({1, config.prefix, config.motion_dim}));
  start_content =
      register_parameter("start_content", at::randn({1, config.prefix, config.content_dim}));
  alignment_mask = register_buffer("alignment_mask", nn::AlignmentMask(l));
  const auto layer = nn::TransformerDecoderLayerOptions(e, config.heads)
                         .dim_feedforward(config.ff_mult * e)
                         .dropout(config.dropout);
  decoder = register_module(
      "decoder", nn::TransformerDecoder(
                     nn::TransformerDecoderOptions(layer, config.layers).aligned_memory(true)));
  emotion_norm = register_module("emotion_norm", nn::AdaLayerNorm(nn::AdaLayerNormOptions(
                                                     e, std::max<int64_t>(config.emotion_dim, 1))));
  if (config.enhancement_dim > 0)
    enhancement_norm = register_module(
        "enhancement_norm",
        nn::AdaLayerNorm(nn::AdaLayerNormOptions(config.emotion_dim, config.enhancement_dim)));
  head = register_module("head", nn::Mlp(nn::MlpOptions(e, e / 2, config.motion_dim)));
}

at::Tensor DenoiserImpl::StartMotion(int64_t batch) const {
  return start_motion.expand({batch, -1, -1});
}

at::Tensor DenoiserImpl::StartContent(int64_t batch) const {
  return start_content.expand({batch, -1, -1});
}

namespace {
void CheckFrames(const at::Tensor& t, const char* name, int64_t b, int64_t l, int64_t c) {
  ETHEAD_CHECK(t.defined() && t.dim() == 3 && t.size(0) == b && t.size(1) == l && t.size(2) == c,
               "denoiser: '", name, "' must be (", b, ", ", l, ", ", c, "), got ",
               t.defined() ? c10::str(t.sizes()) : std::string("nothing"));
}
}  // namespace

at::Tensor DenoiserImpl::forward(const DenoiserInputs& in) {
  return Denoise(in.motion, in.timesteps, Condition(in));
}

DenoiserCondition DenoiserImpl::Condition(const DenoiserInputs& in) {
  ETHEAD_CHECK(in.content.defined() && in.content.dim() == 3, "denoiser: 'content' must be (B, L, ",
               config.content_dim, ")");
  const int64_t b = in.content.size(0), l = config.frames();
  CheckFrames(in.content, "content", b, l, config.content_dim);
  CheckFrames(in.emotion, "emotion", b, l, config.emotion_dim);
  ETHEAD_CHECK(in.shape.defined() && in.shape.dim() == 2 && in.shape.size(0) == b &&
                   in.shape.size(1) == config.shape_dim,
               "denoiser: 'shape' must be (", b, ", ", config.shape_dim, ")");
  ETHEAD_CHECK(!in.padding.defined() ||
                   (in.padding.dim() == 2 && in.padding.size(0) == b && in.padding.size(1) == l),
               "denoiser: 'padding' must be (", b, ", ", l, ")");
  DenoiserCondition c;
  // One template vector for every frame, plus a learned position, plus the
  // face motion the head generator follows.
  c.frame = nn::Linear(shape_proj, in.shape).unsqueeze(1) + pos_embed;
  if (config.cond_motion_dim > 0) {
    CheckFrames(in.cond_motion, "cond_motion", b, l, config.cond_motion_dim);
    c.frame = c.frame + nn::Linear(cond_proj, in.cond_motion);
  }
  // The cross-attention of alignment_mask, computed as what it is: frame i
  // reads speech frame i alone (MultiheadAttention::ForwardAligned).
  c.cross = decoder->Cross(nn::Linear(content_proj, in.content));
  at::Tensor emotion = in.emotion;
  // No emotion source: the AdaLN sees a constant zero condition, i.e. a
  // LayerNorm with the learned affine 1 + b_γ, b_β of its projection's bias.
  if (config.emotion_dim == 0) emotion = at::zeros({b, l, 1}, in.content.options());
  if (config.enhancement_dim > 0) {
    CheckFrames(in.enhancement, "enhancement", b, l, config.enhancement_dim);
    emotion = enhancement_norm(emotion, in.enhancement);
  }
  std::tie(c.emotion_scale, c.emotion_shift) = emotion_norm->Modulation(emotion);
  c.padding = in.padding;
  return c;
}

at::Tensor DenoiserImpl::Denoise(const at::Tensor& motion, const at::Tensor& timesteps,
                                 const DenoiserCondition& c) {
  ETHEAD_CHECK(c.frame.defined(), "denoiser: an empty condition");
  const int64_t b = c.frame.size(0), l = config.frames();
  CheckFrames(motion, "motion", b, l, config.motion_dim);
  ETHEAD_CHECK(timesteps.defined() && timesteps.dim() == 1 && timesteps.size(0) == b,
               "denoiser: 'timesteps' must be (", b, ")");
  const at::Tensor h =
      nn::Linear(motion_proj, motion) + time_embed(timesteps).unsqueeze(1) + c.frame;
  const at::Tensor out =
      decoder->ForwardWithCross(h, c.cross, /*tgt_mask=*/at::Tensor(), c.padding);
  return head(emotion_norm->Modulate(out, {c.emotion_scale, c.emotion_shift}));
}

}  // namespace ethead::diffusion
