// The inference facade: a trained checkpoint on a device turning speech into
// FLAME sequences (DESIGN.md, "File formats"). Audio at any rate is resampled
// to 16 kHz; the speech features are computed once per utterance; the two
// generators sample every 32-frame window conditioned on the last 4 frames
// before it, with windows of many utterances batched into one denoiser call
// (different lengths masked); the output has exactly round(duration × 25)
// frames.
//
//   ethead::pipeline::TalkingHead head("runs/tiny", {});
//   auto out = head.GenerateFile("speech.wav");   // out.sequence.exp (T, 50) ...
//
// Thread safety: one TalkingHead may be shared by threads; its calls are
// serialised (one model, one device stream). Use one object per device for
// parallel work.
#ifndef ETHEAD_PIPELINE_TALKING_HEAD_H_
#define ETHEAD_PIPELINE_TALKING_HEAD_H_

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/diffusion/schedule.h"
#include "ethead/flame/sequence.h"
#include "ethead/train/talking_head_model.h"

namespace ethead::pipeline {

struct InferenceOptions {
  std::string device = "auto";       // auto | cpu | cuda[:N]
  diffusion::SamplerConfig sampler;  // DDPM 500 steps (the paper) or DDIM N; border blend 4
  uint64_t seed = 0;                 // the noise of utterance i is seeded with seed + i
  std::string precision = "fp32";    // "fp32" | "bf16" (bf16 denoisers on CUDA; CPU: fp32)
  bool vertices = false;             // also skin the meshes (T, 5023, 3)
  int64_t batch = 16;                // utterances sampled together
  bool cuda_graphs = true;           // replay the denoiser steps as CUDA graphs (CUDA only)
  bool host_noise = false;           // draw the noise on the CPU (same noise on every device)
  template <typename V>
  void Fields(V& v) {
    v("device", device);
    v("sampler", sampler);
    v("seed", seed);
    v("precision", precision);
    v("vertices", vertices);
    v("batch", batch);
    v("cuda_graphs", cuda_graphs);
    v("host_noise", host_noise);
  }
  void Validate() const;
};

struct Utterance {
  std::vector<float> samples;  // 16 kHz mono
  at::Tensor shape;            // (100,) the subject's FLAME shape; undefined = zero (mean head)
};

struct InferenceResult {
  flame::FlameSequence sequence;  // exp (T, 50), jaw (T, 3), neck (T, 3), shape (100), 25 fps
  at::Tensor vertices;            // (T, V, 3) metres, with head pose; when options.vertices
};

class TalkingHead {
 public:
  // `checkpoint`: a checkpoint folder or a run folder (its newest checkpoint).
  TalkingHead(const std::string& checkpoint, InferenceOptions options);
  ~TalkingHead();

  // `n` samples at `sample_rate` (resampled to 16 kHz when different).
  InferenceResult Generate(const float* samples, int64_t n, double sample_rate,
                           const at::Tensor& shape = {});
  // Decodes any file libsndfile reads; errors name the file.
  InferenceResult GenerateFile(const std::string& path, const at::Tensor& shape = {});
  // Several utterances, batched `options.batch` at a time (sorted by length to
  // keep padding small); results in input order. Utterance i uses seed + i.
  std::vector<InferenceResult> GenerateBatch(const std::vector<Utterance>& utterances);

  const train::TalkingHeadConfig& config() const;
  const InferenceOptions& options() const;
  const std::string& checkpoint() const;         // the resolved checkpoint folder
  const flame::FlameModel& flame_model() const;  // the run's FLAME model (for meshes, previews)

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_TALKING_HEAD_H_
