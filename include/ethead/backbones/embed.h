// The facade behind `ethead embed`: one of the speech backbones, loaded from
// its published weights, turned into arrays for an .npz per clip. It works on
// decoded 16 kHz mono signals; decoding files is the caller's (the CLI uses
// the audio component), so this stays usable from code that has its audio in
// memory.
#ifndef ETHEAD_BACKBONES_EMBED_H_
#define ETHEAD_BACKBONES_EMBED_H_

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <memory>
#include <string>
#include <vector>

#include "ethead/io/npy.h"

namespace ethead::backbones {

struct EmbedOptions {
  std::string model = "wavlm";  // "wavlm" | "emotion2vec"
  std::string weights;          // .safetensors; the config is found beside it
  std::string config;           // optional explicit config file
  // "last" (default), "all", or a hidden-state index 0..layers (HF order,
  // 0 = encoder input). For WavLM "last" is HF's last_hidden_state (with the
  // final layer norm of pre-LN models); "all" is every entry of hidden_states.
  std::string layer = "last";
  double fps = 0;  // 0 keeps the model's 50 Hz frames; else round(duration * fps) frames
  std::string device = "auto";
  void Validate() const;
};

class Embedder {
 public:
  explicit Embedder(const EmbedOptions& options);
  ~Embedder();

  // signal: `n` samples of 16 kHz mono audio. Returns
  //   "features": (T, C), or (layers + 1, T, C) for layer "all",
  //   "frame_rate": () float64, 50 or the requested fps,
  //   "num_samples": () int64,
  //   "utterance": (C) mean over the model's frames of the chosen layer
  //                (emotion2vec only: its utterance-level embedding).
  io::TensorMap Embed(const float* signal, int64_t n) const;

  int64_t num_layers() const;  // hidden states per clip (layers + 1)
  const c10::Device& device() const;

  // Fine-tuning (the paper's second training mode): the chosen layer of a
  // batch of waveforms (B, S) at 16 kHz on the device, aligned to `frames`
  // motion frames: (B, frames, C). Differentiable; layer "all" is not allowed.
  at::Tensor Forward(const at::Tensor& waveform, int64_t frames) const;
  // What trains: WavLM's projection and Transformer (its convolutional
  // feature extractor stays fixed); emotion2vec's last `emotion2vec_blocks`
  // main blocks. Everything else stops requiring gradients.
  void SetFineTuning(int64_t emotion2vec_blocks);
  // The parameters that require gradients, and all parameters and buffers
  // (for checkpoints), named as in the weights file after `prefix`.
  std::vector<std::pair<std::string, at::Tensor>> TrainableParameters(
      const std::string& prefix) const;
  io::TensorMap State(const std::string& prefix) const;
  // Copies every parameter and buffer from `tensors` (names after `prefix`);
  // errors name `origin` and the missing or mis-shaped tensor.
  void LoadState(const io::TensorMap& tensors, const std::string& prefix,
                 const std::string& origin);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::backbones

#endif  // ETHEAD_BACKBONES_EMBED_H_
