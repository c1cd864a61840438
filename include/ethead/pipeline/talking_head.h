// The inference facade: a trained checkpoint on a device turning speech into
// FLAME sequences (docs/design.md, "File formats"). Audio at any rate is resampled
// to 16 kHz; the speech features are computed once per utterance; the two
// generators sample every 32-frame window conditioned on the last 4 frames
// before it, with windows of many utterances batched into one denoiser call
// (different lengths masked) through model::TalkingHeadModel::SampleSequences;
// the output has exactly round(duration × 25) frames. Links the model layer
// only (no training code).
//
//   ethead::pipeline::TalkingHead head("runs/tiny", {});
//   auto out = head.GenerateFile("speech.wav");   // out.sequence.exp (T, 50) ...
//   auto stream = head.OpenStream();              // speech in chunks, frames per window
//
// Thread safety: one TalkingHead may be shared by threads; its calls, and the
// generation of its streams, are serialised (one model, one device stream).
// Use one object per device for parallel work.
#ifndef ETHEAD_PIPELINE_TALKING_HEAD_H_
#define ETHEAD_PIPELINE_TALKING_HEAD_H_

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/diffusion/schedule.h"
#include "ethead/flame/sequence.h"
#include "ethead/model/talking_head_model.h"

namespace ethead::pipeline {

// What a stream adds to the options (TalkingHead::OpenStream, docs/streaming.md).
struct StreamOptions {
  // Audio before a window's first frame its features see (at least 40 ms:
  // what the log-Mel frames of its first frame reach back to).
  double context_ms = 5000;
  // Audio past a window's last frame waited for before it is generated.
  double lookahead_ms = 0;
  // On CUDA: sample a full and a short window of silence when the stream is
  // opened (their own noise; the stream's is untouched), so the CUDA graphs
  // are captured before the first window, not during it.
  bool warmup = true;
  template <typename V>
  void Fields(V& v) {
    v("context_ms", context_ms);
    v("lookahead_ms", lookahead_ms);
    v("warmup", warmup);
  }
  void Validate() const;
};

// The one options core of inference, offline and streaming (`ethead infer`
// and `ethead stream` bind the same flags to it).
struct InferenceOptions {
  std::string device = "auto";       // auto | cpu | cuda[:N]
  diffusion::SamplerConfig sampler;  // DDPM over all steps (the paper) or DDIM; border blend 4
  uint64_t seed = 0;                 // the noise of utterance i is seeded with seed + i
  bool vertices = false;             // also skin the meshes (T, 5023, 3)
  int64_t batch = 16;                // utterances sampled together
  // CUDA graphs, bf16 denoisers (CUDA only: the CPU stays fp32), host noise.
  diffusion::ExecutionOptions execution;
  StreamOptions stream;  // the streams' (OpenStream): a stream's seed is `seed`
  template <typename V>
  void Fields(V& v) {
    v("device", device);
    v("sampler", sampler);
    v("seed", seed);
    v("vertices", vertices);
    v("batch", batch);
    v("execution", execution);
    v("stream", stream);
  }
  void Validate() const;
};

struct Utterance {
  std::vector<float> samples;  // 16 kHz mono, at least model::kMinSamples
  at::Tensor shape;            // (100,) the subject's FLAME shape; undefined = zero (mean head)
};

struct InferenceResult {
  flame::FlameSequence sequence;  // exp (T, 50), jaw (T, 3), neck (T, 3), shape (100), 25 fps
  at::Tensor vertices;            // (T, V, 3) metres, with head pose; when options.vertices
};

// The subject's shape from a ground-truth sequence beside an audio file
// (<clip>.npz with `shape` (100,)), as the field evaluates held-out clips with
// the test subject's template; undefined (the mean head) when there is none
// or it cannot be read (logged).
at::Tensor ShapeBesideAudio(const std::string& audio_path);
// The `shape` (100,) of a sequence .npz the user names (`ethead stream
// --shape`); errors name the file and the member.
at::Tensor ReadShape(const std::string& npz);

class SpeechStream;  // ethead/pipeline/streaming.h

class TalkingHead {
 public:
  // `checkpoint`: a checkpoint folder or a run folder (its newest checkpoint).
  TalkingHead(const std::string& checkpoint, InferenceOptions options);
  ~TalkingHead();

  // `n` samples at `sample_rate` (resampled to 16 kHz when different).
  InferenceResult Generate(const float* samples, int64_t n, double sample_rate,
                           const at::Tensor& shape = {});
  // Decodes any file libsndfile reads (model::LoadUtterance); errors name the file.
  InferenceResult GenerateFile(const std::string& path, const at::Tensor& shape = {});
  // Several utterances, batched `options.batch` at a time (sorted by length to
  // keep padding small); results in input order. Utterance i uses seed + i.
  std::vector<InferenceResult> GenerateBatch(const std::vector<Utterance>& utterances);
  // A stream of speech on this model (ethead/pipeline/streaming.h): audio
  // pushed in chunks at any rate, frames pulled window by window, with the
  // sampler, seed and execution options of this head and options.stream;
  // `shape` as Generate's. The stream refers to this head, which must outlive it.
  std::unique_ptr<SpeechStream> OpenStream(const at::Tensor& shape = {});

  const model::TalkingHeadConfig& config() const;
  const InferenceOptions& options() const;
  const std::string& checkpoint() const;  // the resolved checkpoint folder
  // The run's FLAME model (for meshes, previews), loaded on first use.
  const flame::FlameModel& flame_model() const;

  struct Impl;  // src/pipeline/talking_head_impl.h

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_TALKING_HEAD_H_
