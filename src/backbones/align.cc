#include "ethead/backbones/align.h"

#include <ATen/ATen.h>

#include <cmath>
#include <vector>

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
  ETHEAD_CHECK(features.size(1) >= 1, "ResampleFrames: no input frames");
  if (features.size(1) == frames) return features;
  if (features.size(1) == 1) return features.expand({features.size(0), frames, features.size(2)});
  at::Tensor x = features.transpose(1, 2);  // (B, C, T)
  if (!x.is_floating_point()) x = x.to(at::kFloat);
  const std::vector<int64_t> size = {frames};
  at::Tensor y = at::upsample_linear1d(x, at::IntArrayRef(size), /*align_corners=*/true);
  return y.transpose(1, 2);
}

at::Tensor AlignToMotion(const at::Tensor& features, int64_t samples, double sample_rate,
                         double fps) {
  const int64_t n = MotionFrames(samples, sample_rate, fps);
  ETHEAD_CHECK(n >= 1, "AlignToMotion: ", samples, " samples give no frame at ", fps, " fps");
  return ResampleFrames(features, n);
}

}  // namespace ethead::backbones
