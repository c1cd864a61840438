// Streaming inference: speech pushed in chunks of any size while it arrives,
// FLAME frames pulled as soon as a window of them can be generated
// (docs/streaming.md). A stream is opened on a TalkingHead, as sherpa-onnx's
// recognizer hands out streams: the head holds the model and the options,
// the stream one utterance.
//
//   ethead::pipeline::TalkingHead head("runs/tiny", {});
//   auto stream = head.OpenStream();
//   while (reading) {
//     stream->Push(48000, samples, n);             // any rate (resampled), any n >= 0
//     auto out = stream->Pull();                   // out.exp (k, 50), k = 0 or a window's 32
//   }
//   auto tail = stream->Finish();                  // the rest: round(duration × 25) in all
//
// The generators run window by window exactly as offline generation does
// (diffusion::WindowStream: the same prefixes, noise and border blend), so
// with the same seed and sampler a stream's frames equal TalkingHead's on the
// whole utterance whenever the stream's speech features equal the offline
// ones. Window w (frames [32w, 32w + 32)) is generated once the audio up to
// its last frame, plus `lookahead_ms`, has been pushed: its features are
// computed on the audio from `context_ms` before its first frame to there.
// How far that is from the offline features depends on the source:
//   content "mel"          bit for bit equal (a log-Mel frame's 25 ms window
//                          reaches 22.5 ms before its motion frame; the
//                          context of at least 40 ms covers it)
//   emotion "prosody"      its F0 track (Viterbi over the slice), the saliency
//                          baseline and the 7 utterance statistics come from
//                          the slice, not the utterance: close, not equal
//   "wavlm", "emotion2vec" the transformers attend over the slice, and the
//                          50 Hz -> 25 fps interpolation spans the slice: close,
//                          not equal (the longer the context, the closer)
// A lookahead and context at least the utterance's length give the offline
// features (every slice is the whole utterance) and so the offline frames,
// all at Finish(). Audio at another rate than 16 kHz is resampled as it
// arrives (libsoxr HQ, audio/stream_resample.h): its frames are those of the
// same audio resampled whole up to the filter's rounding.
//
// One stream is used by one thread at a time; streams of one head may live
// on several threads (their generation takes the head's lock).
#ifndef ETHEAD_PIPELINE_STREAMING_H_
#define ETHEAD_PIPELINE_STREAMING_H_

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>

#include "ethead/core/config.h"
#include "ethead/diffusion/generator.h"
#include "ethead/model/talking_head_model.h"
#include "ethead/pipeline/talking_head.h"

namespace ethead::pipeline {

// Consecutive FLAME frames of a stream, on the CPU, float32.
struct StreamFrames {
  int64_t first = 0;  // index of the first frame in the stream
  at::Tensor exp;     // (k, 50)
  at::Tensor jaw;     // (k, 3) axis-angle
  at::Tensor neck;    // (k, 3) axis-angle
  int64_t frames() const { return exp.defined() ? exp.size(0) : 0; }
};

// The generator half of a stream: normalised speech features (as
// model::UtteranceInputs holds them) in, FLAME frames out, window by window.
// Pushing the offline features in chunks of any size gives
// TalkingHeadModel::SampleSequences' frames for that utterance (batch 1).
class MotionStream {
 public:
  // `model` must outlive the stream; `shape` (100,) or undefined (zero).
  // Call every method under InferenceMode.
  MotionStream(model::TalkingHeadModel& model, const diffusion::SamplerConfig& sampler,
               const diffusion::SampleOptions& options, const at::Tensor& shape = {});
  ~MotionStream();
  MotionStream(const MotionStream&) = delete;
  MotionStream& operator=(const MotionStream&) = delete;

  // Appends k >= 0 frames: content (k, content_dim), emotion (k, emotion_dim)
  // and, for a model with input enhancement (enhancement_dim > 0, e.g.
  // "Ours full"), enhancement (k, enhancement_dim); undefined otherwise.
  void Push(const at::Tensor& content, const at::Tensor& emotion,
            const at::Tensor& enhancement = {});
  // Generates up to `max_windows` (< 0: all) of the windows whose frames have
  // all been pushed; with `last`, the frames pushed are the utterance's and
  // its short last window is generated too. Returns their frames (k may be 0).
  StreamFrames Pull(int64_t max_windows = -1, bool last = false);
  int64_t frames_pushed() const;
  int64_t frames_emitted() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class SpeechStream {
 public:
  ~SpeechStream();
  SpeechStream(const SpeechStream&) = delete;
  SpeechStream& operator=(const SpeechStream&) = delete;

  // n >= 0 mono samples in [-1, 1] (finite; checked) at `sample_rate` Hz, in
  // [1000, 768000]; other rates than 16 kHz are resampled as they arrive.
  // A stream takes one rate until Restart.
  void Push(double sample_rate, const float* samples, int64_t n);
  // Generates up to `max_windows` (< 0: all) of the windows that can be
  // generated now and returns their frames (none: k = 0).
  StreamFrames Pull(int64_t max_windows = -1);
  // The audio has ended (the resampler is drained): after it Push throws and
  // Pull also generates the windows that waited for look-ahead and the short last one.
  void EndInput();
  // EndInput() then Pull(): every frame not yet pulled. Throws if the stream
  // holds fewer than model::kMinSamples samples (as offline generation).
  StreamFrames Finish();
  // Forgets the audio and frames: a new utterance with the same model, seed,
  // shape and options.
  void Restart();

  int64_t samples() const;         // 16 kHz samples pushed so far (after resampling)
  int64_t frames_emitted() const;  // pulled so far
  // The frames the stream has in all: round(samples / 16000 · fps) once the
  // input ended, -1 before.
  int64_t total_frames() const;
  bool done() const;       // input ended and every frame pulled
  int64_t window() const;  // T_w, frames per window (32)
  double fps() const;      // frames per second of the output (25)
  // 16 kHz samples that must have been pushed before window w can be
  // generated without EndInput: (w + 1) · T_w frames of audio plus the look-ahead.
  int64_t SamplesNeeded(int64_t w) const;

 private:
  friend class TalkingHead;
  SpeechStream(TalkingHead::Impl& head, const at::Tensor& shape);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_STREAMING_H_
