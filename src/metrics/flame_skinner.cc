#include "ethead/metrics/flame_skinner.h"

#include <ATen/ops/zeros.h>

#include "ethead/core/error.h"
#include "ethead/flame/sequence.h"

namespace ethead::metrics {

FlameSkinner::FlameSkinner(const flame::FlameModel& model, int64_t chunk_frames)
    : model_(model), chunk_frames_(chunk_frames) {
  ETHEAD_CHECK(chunk_frames > 0, "chunk_frames must be positive, got ", chunk_frames);
}

at::Tensor FlameSkinner::FaceVertices(const at::Tensor& exp, const at::Tensor& jaw,
                                      const at::Tensor& shape) const {
  return flame::SkinFrames(model_, exp, jaw, /*neck=*/at::Tensor(), shape, chunk_frames_)
      .vertices.to(at::kDouble);
}

at::Tensor FlameSkinner::Template(const at::Tensor& shape) const {
  const auto opts = at::TensorOptions().dtype(at::kFloat);
  return flame::SkinFrames(model_, at::zeros({1, 0}, opts), at::zeros({1, 3}, opts), at::Tensor(),
                           shape, 1)
      .vertices[0]
      .to(at::kDouble);
}

at::Tensor FlameSkinner::HeadJoints(const at::Tensor& exp, const at::Tensor& jaw,
                                    const at::Tensor& neck, const at::Tensor& shape) const {
  return flame::SkinFrames(model_, exp, jaw, neck, shape, chunk_frames_)
      .joints.slice(1, 2, 5)
      .to(at::kDouble);
}

}  // namespace ethead::metrics
