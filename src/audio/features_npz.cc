// The one place of the audio component that touches tensors: the .npz writer.
#include <ATen/core/Tensor.h>
#include <ATen/ops/from_blob.h>
#include <ATen/ops/scalar_tensor.h>

#include "ethead/audio/features.h"
#include "ethead/io/npy.h"

namespace ethead::audio {
namespace {
at::Tensor Vector(const std::vector<float>& v) {
  return at::from_blob(const_cast<float*>(v.data()), {static_cast<int64_t>(v.size())}, at::kFloat)
      .clone();
}
}  // namespace

void WriteFeaturesNpz(const std::string& path, const Features& f) {
  io::TensorMap arrays;
  arrays["mel"] =
      at::from_blob(const_cast<float*>(f.mel.data.data()), {f.mel.rows, f.mel.cols}, at::kFloat)
          .clone();
  arrays["f0"] = Vector(f.f0);
  arrays["voicing"] = Vector(f.voicing);
  arrays["saliency"] = Vector(f.saliency);
  arrays["frame_rate"] = at::scalar_tensor(f.frame_rate, at::kDouble);
  io::WriteNpz(path, arrays);
}

}  // namespace ethead::audio
