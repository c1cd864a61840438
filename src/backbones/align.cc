#include "ethead/backbones/align.h"

#include <ATen/ATen.h>

#include <cmath>

#include "ethead/core/error.h"

namespace ethead::backbones {

int64_t MotionFrames(int64_t samples, double sample_rate, double fps) {
  ETHEAD_CHECK(sample_rate > 0 && fps > 0, "MotionFrames: sample rate ", sample_rate, " and fps ",
               fps, " must be positive");
  ETHEAD_CHECK(samples >= 0, "MotionFrames: negative sample count ", samples);
  // samples * fps / rate in one division keeps e.g. 16000 * 25 / 16000 exact.
  return static_cast<int64_t>(std::llround(static_cast<double>(samples) * fps / sample_rate));
}

at::Tensor ResampleFrames(const at::Tensor& features, int64_t frames) {
  ETHEAD_CHECK(features.dim() == 3, "ResampleFrames: expected (B, T, C), got ", features.dim(),
               " dimensions");
  ETHEAD_CHECK(frames >= 1, "ResampleFrames: target length must be >= 1, got ", frames);
  const int64_t t = features.size(1);
  ETHEAD_CHECK(t >= 1, "ResampleFrames: no input frames");
  if (t == frames) return features;
  if (t == 1) return features.expand({features.size(0), frames, features.size(2)});
  // Output frame j sits at input position j (T - 1) / (frames - 1) (align
  // corners; 0 for a single frame) and is (1 - w) x[lo] + w x[lo + 1]: two
  // gathers and a weighted sum, in float for half and bfloat16 inputs, with
  // positions and weights made on the features' device (no host copy). This
  // is at::upsample_linear1d(align_corners=true) written out: that CUDA
  // kernel parallelises over the output frames alone, and its backward took
  // 9 ms for one (64, 768, 72) batch of a fine-tuned backbone's features.
  const at::Tensor x = features.is_floating_point() && features.element_size() >= 4
                           ? features
                           : features.to(at::kFloat);
  const double scale = frames > 1 ? static_cast<double>(t - 1) / (frames - 1) : 0.0;
  const at::Tensor pos = at::arange(frames, features.options().dtype(at::kDouble)).mul_(scale);
  const at::Tensor lo = pos.floor().clamp_max_(static_cast<double>(t - 1)).to(at::kLong);
  const at::Tensor hi = (lo + 1).clamp_max_(t - 1);
  const at::Tensor w = (pos - lo).to(x.scalar_type()).view({1, frames, 1});
  at::Tensor y = x.index_select(1, lo).mul(1.0 - w).add_(x.index_select(1, hi).mul(w));
  return features.is_floating_point() ? y.to(features.scalar_type()) : y;
}

at::Tensor AlignToMotion(const at::Tensor& features, int64_t samples, double sample_rate,
                         double fps) {
  const int64_t n = MotionFrames(samples, sample_rate, fps);
  ETHEAD_CHECK(n >= 1, "AlignToMotion: ", samples, " samples give no frame at ", fps, " fps");
  return ResampleFrames(features, n);
}

}  // namespace ethead::backbones
