// The features `ethead embed` writes, from any of its models: a speech
// backbone (backbones::Embedder: WavLM, emotion2vec) or an exported MASE
// encoder (`ethead export-encoder`: mase::SpeechEncoder), as one .npz's
// arrays per clip of decoded 16 kHz mono audio.
#ifndef ETHEAD_PIPELINE_SPEECH_EMBEDDER_H_
#define ETHEAD_PIPELINE_SPEECH_EMBEDDER_H_

#include <memory>
#include <vector>

#include "ethead/backbones/embed.h"
#include "ethead/io/npy.h"

namespace ethead::pipeline {

class SpeechEmbedder {
 public:
  // options.model: "wavlm" | "emotion2vec" (backbones::EmbedOptions) | "mase",
  // whose weights are the model.safetensors of an export-encoder folder (its
  // config.json beside them; --layer and --config do not apply).
  explicit SpeechEmbedder(const backbones::EmbedOptions& options);
  ~SpeechEmbedder();

  // The backbones' arrays (backbones::Embedder::Embed); for MASE "features"
  // (T, C) at 25 fps, T = round(duration x 25) (or options.fps by linear
  // interpolation), "frame_rate", "num_samples" and "utterance" (C), its
  // pooled clip vector.
  io::TensorMap Embed(const std::vector<float>& signal) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_SPEECH_EMBEDDER_H_
