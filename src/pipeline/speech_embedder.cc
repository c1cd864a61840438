#include "ethead/pipeline/speech_embedder.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <cmath>
#include <filesystem>
#include <optional>
#include <string>

#include "ethead/backbones/align.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/mase/speech_encoder.h"

namespace ethead::pipeline {

struct SpeechEmbedder::Impl {
  std::unique_ptr<backbones::Embedder> backbone;
  std::optional<mase::SpeechEncoder> mase;
  double fps = kMotionFps;  // MASE's output rate
};

SpeechEmbedder::SpeechEmbedder(const backbones::EmbedOptions& o) : impl_(std::make_unique<Impl>()) {
  if (o.model != "mase") {
    impl_->backbone = std::make_unique<backbones::Embedder>(o);
    return;
  }
  ETHEAD_CHECK(o.layer == "last", "--layer ", o.layer,
               ": MASE gives its fused tokens only (leave --layer out)");
  ETHEAD_CHECK(o.config.empty(), "--config: MASE reads config.json beside its weights");
  ETHEAD_CHECK(o.fps >= 0 && std::isfinite(o.fps), "--fps: must be > 0, got ", o.fps);
  const std::string dir = std::filesystem::path(o.weights).parent_path().string();
  impl_->mase.emplace(mase::SpeechEncoder::Load(dir.empty() ? "." : dir, ParseDevice(o.device)));
  if (o.fps > 0) impl_->fps = o.fps;
}

SpeechEmbedder::~SpeechEmbedder() = default;

io::TensorMap SpeechEmbedder::Embed(const std::vector<float>& signal) const {
  const int64_t n = static_cast<int64_t>(signal.size());
  if (impl_->backbone) return impl_->backbone->Embed(signal.data(), n);
  c10::InferenceMode guard;
  const mase::SpeechEncoder& encoder = *impl_->mase;
  at::Tensor features = encoder.Encode(signal).to(at::kCPU, at::kFloat);  // (T, C) at 25 fps
  if (impl_->fps != kMotionFps)
    features = backbones::ResampleFrames(features.unsqueeze(0),
                                         backbones::MotionFrames(n, kSpeechRate, impl_->fps))
                   .squeeze(0);
  io::TensorMap out;
  out["features"] = features.contiguous();
  out["frame_rate"] = at::scalar_tensor(impl_->fps, at::kDouble);
  out["num_samples"] = at::scalar_tensor(n, at::kLong);
  out["utterance"] = encoder.Pooled(signal).to(at::kCPU, at::kFloat).contiguous();
  return out;
}

}  // namespace ethead::pipeline
