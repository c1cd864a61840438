#include "ethead/mase/masking.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>

#include <algorithm>
#include <cmath>

#include "ethead/audio/saliency.h"
#include "ethead/core/error.h"
#include "ethead/core/random.h"

namespace ethead::mase {

at::Tensor TimePatchSaliency(const at::Tensor& saliency, int64_t patch_time) {
  ETHEAD_CHECK(saliency.dim() == 2 && saliency.size(1) % patch_time == 0,
               "mase masking: saliency must be (B, frames) with frames a multiple of ", patch_time,
               ", got ", saliency.sizes());
  return saliency.to(at::kFloat).view({saliency.size(0), -1, patch_time}).mean(-1);
}

at::Tensor AudioMaskProbabilities(const at::Tensor& patch_saliency, int64_t freq_patches,
                                  double temperature, double uniform_weight) {
  const int64_t b = patch_saliency.size(0);
  at::Tensor s = patch_saliency.to(at::kFloat).unsqueeze(-1).expand({-1, -1, freq_patches});
  at::Tensor soft = at::softmax(s.reshape({b, -1}) / temperature, -1);
  return (1.0 - uniform_weight) * soft + uniform_weight / double(soft.size(1));
}

at::Tensor BatchShard::Rand(at::IntArrayRef local_shape, const at::TensorOptions& options) const {
  if (world == 1) return at::rand(local_shape, options);
  // Global row g = local row i * world + rank: a (rows, world, ...) view of
  // the global draw, column `rank`.
  std::vector<int64_t> global(local_shape.begin(), local_shape.end());
  global.insert(global.begin() + 1, world);
  return at::rand(global, options).select(1, rank).contiguous();
}

at::Tensor SampleWithoutReplacement(const at::Tensor& probabilities, int64_t k,
                                    const BatchShard& shard) {
  const int64_t n = probabilities.size(1);
  ETHEAD_CHECK(k >= 0 && k <= n, "mase masking: cannot draw ", k, " of ", n, " positions");
  // Gumbel-max over successive draws = top-k of the perturbed log-probabilities
  // (Kool et al. 2019): a draw without replacement in one pass.
  at::Tensor u = shard.Rand(probabilities.sizes(), probabilities.options().dtype(at::kFloat));
  at::Tensor gumbel = -at::log(-at::log(u.clamp(1e-20, 1.0 - 1e-7)));
  at::Tensor keys = at::log(probabilities.to(at::kFloat).clamp_min(1e-30)) + gumbel;
  at::Tensor idx = std::get<1>(at::topk(keys, k, 1, /*largest=*/true, /*sorted=*/false));
  return at::zeros(probabilities.sizes(), probabilities.options().dtype(at::kBool))
      .scatter_(1, idx, true);
}

at::Tensor AudioMask(const MaseConfig& config, const at::Tensor& saliency,
                     const BatchShard& shard) {
  const auto& m = config.masking;
  at::Tensor ps = TimePatchSaliency(saliency, config.audio.patch_time);
  const bool uniform = m.audio_masking == "uniform";
  at::Tensor p = AudioMaskProbabilities(ps, config.FreqPatches(), m.saliency_temperature,
                                        uniform ? 1.0 : m.uniform_weight);
  return SampleWithoutReplacement(p, config.AudioMasked(), shard);
}

double VisualRatio(const MaseMaskingConfig& m, int64_t step, int64_t total_steps) {
  ETHEAD_CHECK(total_steps >= 1, "mase masking: total_steps must be >= 1, got ", total_steps);
  const double f = std::clamp(double(step) / double(total_steps), 0.0, 1.0);
  return m.visual_ratio_start + (m.visual_ratio_end - m.visual_ratio_start) * f;
}

int64_t VisualMaskCount(const MaseConfig& config, int64_t step, int64_t total_steps) {
  const int64_t n = config.VisualTokens();
  const auto k = static_cast<int64_t>(
      std::llround(VisualRatio(config.masking, step, total_steps) * double(n)));
  return std::clamp<int64_t>(k, 1, n - 1);
}

ProsodyEncoderImpl::ProsodyEncoderImpl(const MaseConfig& c) : config(c) { reset(); }

void ProsodyEncoderImpl::reset() {
  const auto& m = config.masking;
  convs = register_module("convs", torch::nn::ModuleList());
  int64_t in = 1;
  for (int64_t i = 0; i < m.prosody_layers; ++i) {
    const int64_t out = i + 1 == m.prosody_layers ? config.width : m.prosody_channels;
    convs->push_back(torch::nn::Conv1d(
        torch::nn::Conv1dOptions(in, out, m.prosody_kernel).padding(m.prosody_kernel / 2)));
    in = out;
  }
}

at::Tensor ProsodyEncoderImpl::forward(const at::Tensor& saliency) {
  ETHEAD_CHECK(saliency.dim() == 2 && saliency.size(1) == config.MelFrames(),
               "mase prosody encoder: saliency must be (B, ", config.MelFrames(), "), got ",
               saliency.sizes());
  at::Tensor x = saliency.to(at::kFloat).unsqueeze(1);  // (B, 1, frames)
  const int64_t n = static_cast<int64_t>(convs->size());
  for (int64_t i = 0; i < n; ++i) {
    x = convs[i]->as<torch::nn::Conv1dImpl>()->forward(x);
    if (i + 1 < n) x = at::gelu(x);
  }
  // Average over each visual time step's frames: (B, width, T_v) -> (B, T_v, width).
  const int64_t steps = config.VisualTimeSteps();
  x = x.view({x.size(0), x.size(1), steps, -1}).mean(-1);
  return x.transpose(1, 2);
}

namespace {
// x (B, T, ...) minus its mean over time: what changes within the clip.
at::Tensor CentredOverTime(const at::Tensor& x) { return x - x.mean(1, /*keepdim=*/true); }
}  // namespace

at::Tensor ProsodyScores(const at::Tensor& visual, const at::Tensor& prosody) {
  const int64_t b = visual.size(0), n = visual.size(1), t = prosody.size(1), d = visual.size(2);
  ETHEAD_CHECK(prosody.dim() == 3 && prosody.size(0) == b && n % t == 0 && prosody.size(2) == d,
               "mase masking: visual ", visual.sizes(), " and prosody ", prosody.sizes(),
               " tokens do not match");
  at::Tensor v = CentredOverTime(visual.to(at::kFloat).view({b, t, n / t, d}));
  at::Tensor p = CentredOverTime(prosody.to(at::kFloat)).unsqueeze(2);  // (B, T, 1, D)
  return at::cosine_similarity(v, p.expand_as(v), -1, 1e-8).reshape({b, n});
}

at::Tensor RankedMask(const at::Tensor& scores, int64_t k, double candidate_factor,
                      const BatchShard& shard) {
  const int64_t b = scores.size(0), n = scores.size(1);
  const int64_t c = std::clamp<int64_t>(std::llround(double(k) * candidate_factor), k, n);
  at::Tensor cand = std::get<1>(at::topk(scores, c, 1, true, true));  // (B, c)
  at::Tensor pick =
      std::get<1>(at::topk(shard.Rand({b, c}, scores.options().dtype(at::kFloat)), k, 1));
  at::Tensor idx = at::gather(cand, 1, pick);
  return at::zeros({b, n}, scores.options().dtype(at::kBool)).scatter_(1, idx, true);
}

at::Tensor RandomMask(int64_t batch, int64_t n, int64_t k, const at::TensorOptions& options,
                      const BatchShard& shard) {
  at::Tensor idx = std::get<1>(at::topk(shard.Rand({batch, n}, options.dtype(at::kFloat)), k, 1));
  return at::zeros({batch, n}, options.dtype(at::kBool)).scatter_(1, idx, true);
}

at::Tensor VisibleIndices(const at::Tensor& mask, int64_t k) {
  const int64_t n = mask.size(1);
  // Visible tokens sort first (key < n), in their original order.
  at::Tensor key = mask.to(at::kLong) * n + at::arange(n, mask.options().dtype(at::kLong));
  at::Tensor order = std::get<1>(at::sort(key, 1));
  return order.narrow(1, 0, n - k);
}

at::Tensor ProsodyInfoNce(const at::Tensor& prosody, const at::Tensor& visual, double temperature) {
  const int64_t b = prosody.size(0), t = prosody.size(1), d = prosody.size(2);
  at::Tensor v = CentredOverTime(visual.to(at::kFloat).view({b, t, -1, d}).mean(2));  // (B, T, D)
  at::Tensor p = CentredOverTime(prosody.to(at::kFloat));
  auto unit = [](const at::Tensor& x) { return x / x.norm(2, {-1}, true).clamp_min(1e-8); };
  at::Tensor logits = at::matmul(unit(p), unit(v).transpose(1, 2)) / temperature;  // (B, T, T)
  at::Tensor target = at::arange(t, logits.options().dtype(at::kLong)).repeat({b});
  return at::cross_entropy_loss(logits.reshape({b * t, t}), target);
}

MaskDraws DrawMasks(const MaseConfig& config, const std::vector<float>& saliency, int64_t draws,
                    uint64_t seed, const std::vector<int64_t>& steps, int64_t total_steps,
                    const std::string& origin) {
  const int64_t frames = config.MelFrames(), tp = config.TimePatches(), fp = config.FreqPatches();
  const double fps = config.audio.mel.sample_rate / double(config.audio.mel.hop_length);
  ETHEAD_CHECK(static_cast<int64_t>(saliency.size()) >= frames, origin, ": ", saliency.size(),
               " log-Mel frames (", saliency.size() / fps, " s); one MASE window needs ", frames,
               " (", frames / fps, " s, window_frames = ", config.window_frames, ")");
  ETHEAD_CHECK(draws >= 1, "masks: --draws must be >= 1, got ", draws);
  const std::vector<float> window(saliency.begin(), saliency.begin() + frames);
  const audio::FeatureMatrix ps =
      audio::PatchSaliency(window, config.audio.patch_time, config.audio.patch_time, fp);
  ETHEAD_CHECK(ps.rows == tp, "masks: ", ps.rows, " time patches, expected ", tp);
  MaskDraws out;
  out.patch_saliency = at::empty({tp}, at::kFloat);
  for (int64_t t = 0; t < tp; ++t) out.patch_saliency[t] = ps(t, 0);
  SeedEverything(seed);
  const auto& m = config.masking;
  at::Tensor p = AudioMaskProbabilities(out.patch_saliency.unsqueeze(0).expand({draws, tp}), fp,
                                        m.saliency_temperature,
                                        m.audio_masking == "uniform" ? 1.0 : m.uniform_weight);
  out.audio_mask = SampleWithoutReplacement(p, config.AudioMasked()).view({draws, tp, fp});
  out.total_steps = total_steps;
  out.steps = at::empty({static_cast<int64_t>(steps.size())}, at::kLong);
  out.visual_ratio = at::empty({static_cast<int64_t>(steps.size())}, at::kDouble);
  for (size_t i = 0; i < steps.size(); ++i) {
    ETHEAD_CHECK(steps[i] >= 0, "masks: steps must be >= 0, got ", steps[i]);
    out.steps[i] = steps[i];
    out.visual_ratio[i] = VisualRatio(m, steps[i], total_steps);
  }
  return out;
}

}  // namespace ethead::mase
