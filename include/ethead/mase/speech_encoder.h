// The transferable module: MASE's speech encoder, kept from the teacher after
// pre-training (the paper: "only the speech encoder from the teacher network
// is retained"). It is the teacher's audio branch and its fusion, run with the
// learnable placeholder tokens in place of the visual sequence, as modality
// dropout trained it to. Depends on core, io, audio and nn only: animation
// code links ethead::mase without the trainer or the generators.
//
// Utterances of any length >= one patch (patch_time log-Mel frames, 0.16 s):
// the log-Mel is padded to whole time patches; up to one window (2.56 s in the
// paper configuration) it is one window whose padded patches no token attends
// to; longer, windows of the training length with a hop of half a window
// (whole patches), the last one ending at the end, and every frame averaged
// over the windows that cover it. Each time patch's feature is the mean of its
// fused tokens over frequency; frames at 25 fps are linearly interpolated
// between time-patch centres (4 frames a patch).
#ifndef ETHEAD_MASE_SPEECH_ENCODER_H_
#define ETHEAD_MASE_SPEECH_ENCODER_H_

#include <c10/core/Device.h>

#include <memory>
#include <string>
#include <vector>

#include "ethead/audio/mel.h"
#include "ethead/io/npy.h"
#include "ethead/mase/config.h"
#include "ethead/mase/modules.h"
#include "ethead/mase/self_distillation.h"

namespace ethead::mase {

// The identity of an exported speech encoder (`ethead export-encoder`):
// "sha256:<hex of dir/model.safetensors>;width:<D>" with D from
// dir/config.json. Errors name the missing or bad file.
std::string EncoderFingerprint(const std::string& dir);

class SpeechEncoder {
 public:
  // A randomly initialised encoder of `config` (the probe's baseline).
  explicit SpeechEncoder(const MaseConfig& config, c10::Device device = c10::kCPU);

  // dir/config.json ({"model": MaseConfig}) and dir/model.safetensors
  // (audio.*, fusion.*); errors name the file and the tensor.
  static SpeechEncoder Load(const std::string& dir, c10::Device device = c10::kCPU);
  // Writes both files into `dir` atomically (the folder appears complete or not at all).
  void Save(const std::string& dir) const;

  int64_t dim() const { return config_.width; }
  const MaseConfig& config() const { return config_; }
  // Where it runs (its parameters and the windows' products); Encode's output is on the CPU.
  c10::Device device() const { return device_; }

  // samples (N,) float at audio.mel.sample_rate (16 kHz) -> per-frame features
  // (round(N / 640), dim) float32 on the CPU, 25 fps. Throws for fewer than
  // one patch of log-Mel frames (2,400 samples at the defaults) or a
  // non-finite sample.
  at::Tensor Encode(const std::vector<float>& samples) const;
  // The clip vector: the mean of Encode over frames, (dim,).
  at::Tensor Pooled(const std::vector<float>& samples) const;

  // Parameters and buffers by name (audio.*, fusion.*), the teacher's names.
  io::TensorMap State() const;
  void LoadState(const io::TensorMap& state, const std::string& source);

 private:
  MaseConfig config_;
  c10::Device device_;
  AudioBranch audio_{nullptr};
  Fusion fusion_{nullptr};
  std::shared_ptr<audio::MelSpectrogram> mel_;
};

// The teacher's speech encoder of a pre-training model, on its device.
SpeechEncoder ExtractSpeechEncoder(const SelfDistillationImpl& model);
inline SpeechEncoder ExtractSpeechEncoder(const SelfDistillation& model) {
  return ExtractSpeechEncoder(*model);
}

}  // namespace ethead::mase

#endif  // ETHEAD_MASE_SPEECH_ENCODER_H_
