#include "ethead/model/motion_stats.h"

#include <ATen/ATen.h>

namespace ethead::model {

void MotionStats::Save(io::TensorMap& out) const {
  out["stats.face_mean"] = face_mean.cpu();
  out["stats.face_std"] = face_std.cpu();
  out["stats.head_mean"] = head_mean.cpu();
  out["stats.head_std"] = head_std.cpu();
  out["stats.content_mean"] = content_mean.cpu();
  out["stats.content_std"] = content_std.cpu();
  out["stats.emotion_mean"] = emotion_mean.cpu();
  out["stats.emotion_std"] = emotion_std.cpu();
  if (enhancement_mean.defined()) {
    out["stats.enhancement_mean"] = enhancement_mean.cpu();
    out["stats.enhancement_std"] = enhancement_std.cpu();
  }
}

MotionStats MotionStats::Load(const io::TensorMap& in, const std::string& origin) {
  MotionStats s;
  s.face_mean = io::NpzGet(in, "stats.face_mean", origin);
  s.face_std = io::NpzGet(in, "stats.face_std", origin);
  s.head_mean = io::NpzGet(in, "stats.head_mean", origin);
  s.head_std = io::NpzGet(in, "stats.head_std", origin);
  s.content_mean = io::NpzGet(in, "stats.content_mean", origin);
  s.content_std = io::NpzGet(in, "stats.content_std", origin);
  s.emotion_mean = io::NpzGet(in, "stats.emotion_mean", origin);
  s.emotion_std = io::NpzGet(in, "stats.emotion_std", origin);
  if (in.count("stats.enhancement_mean")) {
    s.enhancement_mean = io::NpzGet(in, "stats.enhancement_mean", origin);
    s.enhancement_std = io::NpzGet(in, "stats.enhancement_std", origin);
  }
  return s;
}

at::Tensor MotionStats::NormaliseContent(const at::Tensor& x) const {
  return (x - content_mean) / content_std;
}
at::Tensor MotionStats::NormaliseEmotion(const at::Tensor& x) const {
  return (x - emotion_mean) / emotion_std;
}
at::Tensor MotionStats::NormaliseEnhancement(const at::Tensor& x) const {
  return (x - enhancement_mean) / enhancement_std;
}
at::Tensor MotionStats::NormaliseFace(const at::Tensor& x) const {
  return (x - face_mean) / face_std;
}
at::Tensor MotionStats::DenormaliseFace(const at::Tensor& x) const {
  return x * face_std + face_mean;
}
at::Tensor MotionStats::NormaliseHead(const at::Tensor& x) const {
  return (x - head_mean) / head_std;
}
at::Tensor MotionStats::DenormaliseHead(const at::Tensor& x) const {
  return x * head_std + head_mean;
}
MotionStats MotionStats::To(const c10::Device& d) const {
  MotionStats s{face_mean.to(d),    face_std.to(d),    head_mean.to(d),    head_std.to(d),
                content_mean.to(d), content_std.to(d), emotion_mean.to(d), emotion_std.to(d),
                at::Tensor(),       at::Tensor()};
  if (enhancement_mean.defined()) {
    s.enhancement_mean = enhancement_mean.to(d);
    s.enhancement_std = enhancement_std.to(d);
  }
  return s;
}

}  // namespace ethead::model
