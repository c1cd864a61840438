// The normalisation statistics of a trained talking-head model: per-channel
// mean and standard deviation of the training motion and speech features,
// stored with the checkpoint ("stats.*" in model.safetensors). The network
// sees (x − mean) / std: the speech features are standardised the same way,
// so that sources of any scale (log-Mel, WavLM) enter the network at unit
// scale. data::ComputeMotionStats computes them from training clips.
#ifndef ETHEAD_MODEL_MOTION_STATS_H_
#define ETHEAD_MODEL_MOTION_STATS_H_

#include <ATen/core/Tensor.h>

#include <string>

#include "ethead/io/npy.h"

namespace ethead::model {

struct MotionStats {
  at::Tensor face_mean, face_std;        // (50 + J,)
  at::Tensor head_mean, head_std;        // (6,)
  at::Tensor content_mean, content_std;  // (content_dim,)
  at::Tensor emotion_mean, emotion_std;  // (emotion_dim,)
  // (enhancement_dim,), undefined without input enhancement (then not saved)
  at::Tensor enhancement_mean, enhancement_std;
  // Tensors under "stats.face_mean" ... for the checkpoint.
  void Save(io::TensorMap& out) const;
  static MotionStats Load(const io::TensorMap& in, const std::string& origin);
  at::Tensor NormaliseFace(const at::Tensor& x) const;
  at::Tensor DenormaliseFace(const at::Tensor& x) const;
  at::Tensor NormaliseHead(const at::Tensor& x) const;
  at::Tensor DenormaliseHead(const at::Tensor& x) const;
  at::Tensor NormaliseContent(const at::Tensor& x) const;
  at::Tensor NormaliseEmotion(const at::Tensor& x) const;
  at::Tensor NormaliseEnhancement(const at::Tensor& x) const;
  MotionStats To(const c10::Device& device) const;
};

}  // namespace ethead::model

#endif  // ETHEAD_MODEL_MOTION_STATS_H_
