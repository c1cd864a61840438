// The SequenceSkinner of `ethead eval`: FLAME linear blend skinning from the
// flame component. Face vertices at zero head pose (neck and global rotation
// zero, jaw kept) for LVE/EVE/FDD; the jaw and both eye joints skinned with
// the head rotation for FID_k.
#ifndef ETHEAD_METRICS_FLAME_SKINNER_H_
#define ETHEAD_METRICS_FLAME_SKINNER_H_

#include "ethead/flame/flame_model.h"
#include "ethead/metrics/folder_eval.h"

namespace ethead::metrics {

class FlameSkinner : public SequenceSkinner {
 public:
  // Keeps a reference: `model` must outlive the skinner. Frames are skinned
  // `chunk_frames` at a time on the model's device.
  explicit FlameSkinner(const flame::FlameModel& model, int64_t chunk_frames = 256);

  // exp (T, E), jaw (T, 3), shape (S) -> (T, V, 3) float64 on the CPU.
  at::Tensor FaceVertices(const at::Tensor& exp, const at::Tensor& jaw,
                          const at::Tensor& shape) const override;
  // shape (S) -> (V, 3): zero expression and pose.
  at::Tensor Template(const at::Tensor& shape) const override;
  // -> (T, 3, 3): FLAME joints 2 (jaw), 3 and 4 (eyes) with the neck rotation.
  at::Tensor HeadJoints(const at::Tensor& exp, const at::Tensor& jaw, const at::Tensor& neck,
                        const at::Tensor& shape) const override;

 private:
  const flame::FlameModel& model_;
  int64_t chunk_frames_;
};

}  // namespace ethead::metrics

#endif  // ETHEAD_METRICS_FLAME_SKINNER_H_
