#include "ethead/metrics/flame_skinner.h"

#include <ATen/ops/cat.h>
#include <ATen/ops/zeros.h>
#include <c10/core/InferenceMode.h>

#include <vector>

#include "ethead/core/error.h"

namespace ethead::metrics {

FlameSkinner::FlameSkinner(const flame::FlameModel& model, int64_t chunk_frames)
    : model_(model), chunk_frames_(chunk_frames) {
  ETHEAD_CHECK(chunk_frames > 0, "chunk_frames must be positive, got ", chunk_frames);
}

namespace {
at::Tensor On(const at::Tensor& t, const flame::FlameModel& m) {
  return t.to(m.device(), m.dtype());
}
}  // namespace

at::Tensor FlameSkinner::FaceVertices(const at::Tensor& exp, const at::Tensor& jaw,
                                      const at::Tensor& shape) const {
  c10::InferenceMode guard;
  const int64_t t = exp.size(0);
  std::vector<at::Tensor> parts;
  for (int64_t s = 0; s < t; s += chunk_frames_) {
    const int64_t e = std::min(t, s + chunk_frames_);
    flame::FlameParams p;
    p.shape = On(shape, model_).view({1, -1});
    p.expression = On(exp.slice(0, s, e), model_).unsqueeze(0);
    p.jaw_pose = On(jaw.slice(0, s, e), model_).unsqueeze(0);
    parts.push_back(model_.Forward(p).vertices[0].to(at::kCPU, at::kDouble));
  }
  return at::cat(parts, 0);
}

at::Tensor FlameSkinner::Template(const at::Tensor& shape) const {
  c10::InferenceMode guard;
  flame::FlameParams p;
  p.shape = On(shape, model_).view({1, -1});
  p.jaw_pose =
      at::zeros({1, 1, 3}, at::TensorOptions().device(model_.device()).dtype(model_.dtype()));
  return model_.Forward(p).vertices[0][0].to(at::kCPU, at::kDouble);
}

at::Tensor FlameSkinner::HeadJoints(const at::Tensor& exp, const at::Tensor& jaw,
                                    const at::Tensor& neck, const at::Tensor& shape) const {
  c10::InferenceMode guard;
  const int64_t t = exp.size(0);
  std::vector<at::Tensor> parts;
  for (int64_t s = 0; s < t; s += chunk_frames_) {
    const int64_t e = std::min(t, s + chunk_frames_);
    flame::FlameParams p;
    p.shape = On(shape, model_).view({1, -1});
    p.expression = On(exp.slice(0, s, e), model_).unsqueeze(0);
    p.jaw_pose = On(jaw.slice(0, s, e), model_).unsqueeze(0);
    p.neck_pose = On(neck.slice(0, s, e), model_).unsqueeze(0);
    parts.push_back(model_.Forward(p).joints[0].slice(1, 2, 5).to(at::kCPU, at::kDouble));
  }
  return at::cat(parts, 0);
}

}  // namespace ethead::metrics
