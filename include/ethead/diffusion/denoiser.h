// The denoising network of both generators (paper, "Architecture"): one
// architecture, two instances. Per frame, an input MLP encodes the noisy
// motion (preceded by T_p clean prefix frames), the diffusion timestep and the
// template (FLAME shape coefficients); a Transformer decoder cross-attends the
// content features (WavLM) through the alignment mask; AdaLN modulates the
// decoder output with the emotion features (emotion2vec); an output MLP
// predicts the clean motion of every frame, prefix included.
//
// Plug-in point 1 ("Input Enhancement"): with `enhancement_dim` > 0, a second
// AdaLN lets the motion-aligned speech encoder's features (or the normalised
// F0) modulate the emotion features before they modulate the decoder output:
//   emotion' = LN(emotion) · (1 + γ(enh)) + β(enh), [γ, β] = W enh + b
// (W, b zero-initialised: at the start emotion' = LN(emotion)).
// With `emotion_dim` 0 (no emotion source) the decoder's AdaLN gets a
// constant zero condition: a LayerNorm with a learned affine.
// The head generator is the same network with `cond_motion_dim` > 0: the face
// generator's output for the same frames joins the input MLP.
#ifndef ETHEAD_DIFFUSION_DENOISER_H_
#define ETHEAD_DIFFUSION_DENOISER_H_

#include <torch/nn/modules/linear.h>

#include <vector>

#include "ethead/nn/blocks.h"
#include "ethead/nn/transformer.h"

namespace ethead::diffusion {

// The JSON form holds the architecture and the input widths the trained
// network was built for; the window, the prefix, the number of diffusion
// timesteps, the motion widths and the shape width are the talking-head
// model's (model::TalkingHeadConfig::FaceDenoiser / HeadDenoiser set them),
// so they are stated once there and are not JSON keys here.
struct DenoiserConfig {
  int64_t motion_dim = 51;      // face: 50 expression + jaw pitch; head: 6 (6D rotation)
  int64_t cond_motion_dim = 0;  // head generator: the face motion it is conditioned on
  int64_t content_dim = 768;    // WavLM hidden size
  int64_t emotion_dim =
      768;  // emotion2vec hidden size; 0 = no emotion source (AdaLN unconditioned)
  int64_t enhancement_dim = 0;  // motion-aligned encoder features; 0 = off
  int64_t shape_dim = 100;      // FLAME shape coefficients (the template)
  int64_t width = 512;
  int64_t layers = 8;
  int64_t heads = 8;
  int64_t ff_mult = 4;
  double dropout = 0.1;
  int64_t window = 32;          // T_w
  int64_t prefix = 4;           // T_p
  int64_t num_timesteps = 500;  // diffusion timesteps T (the timestep table has T + 1 rows)

  template <typename V>
  void Fields(V& v) {
    v("content_dim", content_dim);
    v("emotion_dim", emotion_dim);
    v("enhancement_dim", enhancement_dim);
    v("width", width);
    v("layers", layers);
    v("heads", heads);
    v("ff_mult", ff_mult);
    v("dropout", dropout);
  }
  void Validate() const;
  int64_t frames() const { return prefix + window; }
};

// All per-frame tensors span L = prefix + window frames.
struct DenoiserInputs {
  at::Tensor motion;       // (B, L, motion_dim): clean prefix frames, then noisy frames x_t
  at::Tensor timesteps;    // (B,) int64 diffusion timestep in [1, num_timesteps]
  at::Tensor shape;        // (B, shape_dim)
  at::Tensor content;      // (B, L, content_dim)
  at::Tensor emotion;      // (B, L, emotion_dim) (emotion_dim 0: (B, L, 0) or undefined)
  at::Tensor enhancement;  // (B, L, enhancement_dim), required iff enhancement_dim > 0
  at::Tensor cond_motion;  // (B, L, cond_motion_dim), required iff cond_motion_dim > 0
  at::Tensor padding;      // optional (B, L) bool, true = padded frame (not attended)
};

// What a window's conditioning contributes to each of its denoising steps. It
// does not depend on the noisy motion or the step, so a sampler computes it
// once per window (Condition) and reuses it for every step (Denoise): the
// speech reaches the decoder through the aligned cross-attention, whose output
// is the memory's value projection alone. All (B, L, width) unless noted.
struct DenoiserCondition {
  at::Tensor frame;                         // template, position and conditioning-motion embeddings
  std::vector<at::Tensor> cross;            // each decoder layer's cross-attention output
  at::Tensor emotion_scale, emotion_shift;  // AdaLN of the decoder output: 1 + γ, β
  at::Tensor padding;                       // (B, L) bool, or undefined
};

class DenoiserImpl : public torch::nn::Cloneable<DenoiserImpl> {
 public:
  explicit DenoiserImpl(DenoiserConfig config);
  void reset() override;

  // Predicted clean motion (B, L, motion_dim); Denoise(in.motion, in.timesteps,
  // Condition(in)).
  at::Tensor forward(const DenoiserInputs& in);
  // `in`'s conditioning (motion and timesteps unused); in training, with fresh
  // dropout of the cross-attention at every call.
  DenoiserCondition Condition(const DenoiserInputs& in);
  // motion (B, L, motion_dim), timesteps (B,) -> predicted clean motion.
  at::Tensor Denoise(const at::Tensor& motion, const at::Tensor& timesteps,
                     const DenoiserCondition& condition);

  // The learned start prefix of a first window: motion (B, prefix, motion_dim)
  // and content features (B, prefix, content_dim).
  at::Tensor StartMotion(int64_t batch) const;
  at::Tensor StartContent(int64_t batch) const;

  DenoiserConfig config;
  torch::nn::Linear motion_proj{nullptr}, shape_proj{nullptr}, content_proj{nullptr};
  torch::nn::Linear cond_proj{nullptr};
  nn::TimestepEmbedding time_embed{nullptr};
  at::Tensor pos_embed, start_motion, start_content;
  // (L, L) bool, true = masked: the diagonal mask the decoder's aligned
  // cross-attention realises (motion frame i reads speech frame i). A buffer,
  // so checkpoints carry it for PyTorch's nn.TransformerDecoder (memory_mask;
  // bench/eager_reference.py) and for DiffPoseTalk-style code.
  at::Tensor alignment_mask;
  nn::TransformerDecoder decoder{nullptr};
  nn::AdaLayerNorm emotion_norm{nullptr};      // decoder output modulated by emotion
  nn::AdaLayerNorm enhancement_norm{nullptr};  // emotion modulated by the MASE features
  nn::Mlp head{nullptr};
};
TORCH_MODULE(Denoiser);

}  // namespace ethead::diffusion

#endif  // ETHEAD_DIFFUSION_DENOISER_H_
