// MASE's masking (the paper's appendix, "Emotion-Aware Audio Masking" and
// "Emotion-Aware Visual Masking"), batched on the device and free of host
// synchronisation; random draws use the device's default generator.
//
// Audio: a time patch's saliency is the mean |z(log F0)| over the log-Mel
// frames it spans, broadcast along frequency; the sampling distribution over
// all time x frequency patches is p = (1 - u) softmax(s / temperature) + u / N;
// exactly round(ratio N) distinct patches are drawn from it without
// replacement (Gumbel top-k). The "uniform" variant draws from 1 / N.
//
// Visual: a light 1D convolutional encoder turns the |z| trajectory into one
// prosody token per visual time step; a visual token's score is the cosine
// between it (the teacher's, detached) and the prosody token of its time step,
// both centred over the clip's time steps (a correlation);
// the top round(K candidate_factor) tokens are candidates, K of them masked
// uniformly at random. K = round(r N_v), r rising linearly over training. The
// prosody encoder learns by an InfoNCE over the time steps of each clip (our
// choice, docs/mase.md). The "random" variant masks K tokens uniformly.
#ifndef ETHEAD_MASE_MASKING_H_
#define ETHEAD_MASE_MASKING_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <string>
#include <vector>

#include "ethead/mase/config.h"

namespace ethead::mase {

// Which rows of a step's global batch one process holds under data
// parallelism (av::AvWindowSampler's: rows rank, rank + world, ...). Every
// random draw of a step is made for the whole global batch and cut to these
// rows, so `world` processes together draw exactly what one process draws
// with the whole batch. The default is the whole batch.
struct BatchShard {
  int64_t rank = 0, world = 1;
  // Uniform [0, 1) of `local_shape` (its first dimension the local rows).
  at::Tensor Rand(at::IntArrayRef local_shape, const at::TensorOptions& options) const;
};

// saliency (B, mel_frames) -> (B, mel_frames / patch_time): the mean over each
// time patch's frames (audio::PatchSaliency's aggregation, on tensors).
at::Tensor TimePatchSaliency(const at::Tensor& saliency, int64_t patch_time);

// patch_saliency (B, T_p) -> (B, T_p * F_p) sampling probabilities in the
// audio tokens' (time, frequency) order: (1 - u) softmax(s / temperature) over
// all patches (s broadcast along frequency) + u / (T_p F_p).
at::Tensor AudioMaskProbabilities(const at::Tensor& patch_saliency, int64_t freq_patches,
                                  double temperature, double uniform_weight);

// Exactly k distinct positions per row drawn without replacement from
// probabilities (B, N) (Gumbel top-k: top-k of log p + Gumbel noise) ->
// (B, N) bool, true = masked.
at::Tensor SampleWithoutReplacement(const at::Tensor& probabilities, int64_t k,
                                    const BatchShard& shard = {});

// The student's audio mask for saliency (B, mel_frames) under `config`
// (masking.audio_masking "emotion" or "uniform") -> (B, audio_tokens) bool.
at::Tensor AudioMask(const MaseConfig& config, const at::Tensor& saliency,
                     const BatchShard& shard = {});

// r(step) = start + (end - start) * clamp(step / total_steps, 0, 1).
double VisualRatio(const MaseMaskingConfig& masking, int64_t step, int64_t total_steps);
// K = round(r(step) N_v), at least 1 and below N_v.
int64_t VisualMaskCount(const MaseConfig& config, int64_t step, int64_t total_steps);

// The prosody encoder: `prosody_layers` Conv1d (kernel prosody_kernel, GELU
// between) from the |z| trajectory to `width` channels, average-pooled to
// the visual time steps.
class ProsodyEncoderImpl : public torch::nn::Cloneable<ProsodyEncoderImpl> {
 public:
  explicit ProsodyEncoderImpl(const MaseConfig& config);
  void reset() override;
  // saliency (B, mel_frames) -> prosody tokens (B, visual_time_steps, width).
  at::Tensor forward(const at::Tensor& saliency);

  MaseConfig config;
  torch::nn::ModuleList convs{nullptr};
};
TORCH_MODULE(ProsodyEncoder);

// The correlation of a visual token with the clip's prosody: with x~ = x minus
// its mean over the clip's time steps (per spatial position for the visual
// tokens), score(t, s) = cosine(visual~ (b, t, s), prosody~ (b, t)). Static
// content (background, identity) cancels; what moves with the prosody scores
// high. visual (B, N_v, D) in (time, space) order, prosody (B, T_v, D) -> (B, N_v).
at::Tensor ProsodyScores(const at::Tensor& visual, const at::Tensor& prosody);

// Ranking-based mask: candidates = the round(k * candidate_factor) (at most N)
// highest scores of (B, N); k of them masked uniformly at random -> (B, N) bool.
at::Tensor RankedMask(const at::Tensor& scores, int64_t k, double candidate_factor,
                      const BatchShard& shard = {});

// k of N tokens per row uniformly at random -> (B, N) bool.
at::Tensor RandomMask(int64_t batch, int64_t n, int64_t k, const at::TensorOptions& options,
                      const BatchShard& shard = {});

// Indices of the visible tokens of a mask (B, N) bool with the same number of
// masked tokens in every row, ascending -> (B, N - k) int64.
at::Tensor VisibleIndices(const at::Tensor& mask, int64_t k);

// InfoNCE over time within each clip: logits[b, i, j] = cos(prosody~ (b, i),
// v~ (b, j)) / temperature with v the mean over space of the visual tokens at
// a time step and ~ the centring over time of ProsodyScores; positive j = i;
// prosody (B, T_v, D), visual (B, N_v, D) (detach it: only the prosody
// encoder learns) -> mean cross-entropy, a scalar.
at::Tensor ProsodyInfoNce(const at::Tensor& prosody, const at::Tensor& visual, double temperature);

// What `ethead masks` writes: `draws` audio masks of one clip's first window
// and the visual ratio schedule at given steps.
struct MaskDraws {
  at::Tensor patch_saliency;  // (T_p,) float32, audio::PatchSaliency of the window
  at::Tensor audio_mask;      // (draws, T_p, F_p) bool, true = masked
  at::Tensor steps;           // (S,) int64
  at::Tensor visual_ratio;    // (S,) float64, VisualRatio at each step
  int64_t total_steps = 0;
};

// saliency: the clip's |z(log F0)| per log-Mel frame (audio::Features::saliency),
// at least config.MelFrames() frames (the first window is used; fewer is an
// error naming `origin`). Reseeds LibTorch's default CPU generator with `seed`
// and draws all masks in one batch on the CPU.
MaskDraws DrawMasks(const MaseConfig& config, const std::vector<float>& saliency, int64_t draws,
                    uint64_t seed, const std::vector<int64_t>& steps, int64_t total_steps,
                    const std::string& origin);

}  // namespace ethead::mase

#endif  // ETHEAD_MASE_MASKING_H_
