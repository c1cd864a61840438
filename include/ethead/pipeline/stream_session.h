// Serving one speech stream end to end, as `ethead stream` does, for any
// program that does the same: audio chunks arriving from a reader thread
// (raw 16-bit PCM from a file descriptor, or decoded samples paced as they
// play), fed into a SpeechStream, each window's frames encoded (JSON lines or
// .npy) and handed to a sink as soon as they exist, and every window's latency
// recorded (audio received -> frames written, and the delay of its first
// frame) with a summary (docs/streaming.md, "Latency").
#ifndef ETHEAD_PIPELINE_STREAM_SESSION_H_
#define ETHEAD_PIPELINE_STREAM_SESSION_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/pipeline/streaming.h"

namespace ethead::pipeline {

using StreamClock = std::chrono::steady_clock;

// Audio arriving in chunks at its own rate, with the time each arrived (read
// by a thread of its own, so the arrival times are the input's, not when the
// generator got round to them).
class ChunkSource {
 public:
  struct Chunk {
    std::vector<float> samples;  // at rate()
    StreamClock::time_point arrived;
  };
  // Raw 16-bit little-endian mono PCM at `rate` Hz from file descriptor `fd`,
  // `chunk_samples` at a time (a pipe gives what it has).
  static std::shared_ptr<ChunkSource> Pcm(int fd, double rate, int64_t chunk_samples);
  // Samples at `rate` in chunks; with `realtime` each chunk arrives once its
  // last sample has been spoken, counted from when the source is made (make
  // it once the stream is open: loading is no window's latency).
  static std::shared_ptr<ChunkSource> Samples(std::vector<float> samples, double rate,
                                              int64_t chunk_samples, bool realtime);
  ~ChunkSource();

  double rate() const;
  // Waits for at least one chunk or the end; returns the chunks so far.
  // `ended`: the input is over; `error`: why it failed ("" when it did not).
  std::vector<Chunk> Take(bool* ended, std::string* error);
  StreamClock::time_point end_time() const;  // when the input ended

  struct State;

 private:
  explicit ChunkSource(double rate);
  std::shared_ptr<State> state_;
};

// One JSON line per frame: {"frame", "time", "exp" [50], "jaw" [3], "neck" [3]}.
std::string FramesJsonl(const StreamFrames& frames, double fps);
// One .npy array (k, 56) float32: exp 50, jaw 3, neck 3.
std::string FramesNpy(const StreamFrames& frames);

// Writes all of `bytes` to file descriptor `fd`; a reader that closed the
// pipe (EPIPE; ignore SIGPIPE to get it) or any other failure is an
// ethead::Error naming how many complete frames were written before.
void WriteAll(int fd, const std::string& bytes, int64_t frames_before);

// The lines `ethead stream` prints on standard error: one window's record,
// and the summary (with the window length and the look-ahead it waited for).
std::string WindowLine(const Json& window);
std::string SummaryLine(const Json& summary, int64_t window_frames, double lookahead_ms);

struct SessionOptions {
  std::string format = "jsonl";  // "jsonl" | "npy"
  // Called with each window's record (also in the result) as it is written.
  std::function<void(const Json&)> on_window;
};

struct SessionResult {
  int64_t frames = 0;
  Json summary;  // frames, expected_frames, windows, audio_s, wall_s,
                 // latency_ms_{mean,p50,p95,max}, first_frame_delay_ms_{p50,max}, floor_ms
  Json windows = Json::array();  // per window: window, first_frame, frames, audio_s,
                                 // latency_ms, first_frame_delay_ms, at_end
};

// Feeds `source` into `stream` until the input ends and every frame is out,
// handing each window's encoded frames to `sink` (which may throw to stop).
// An input that fails is an error after the windows its whole samples
// completed (naming how many frames were written before it); the frames
// written are checked against the stream's total.
SessionResult RunSession(
    SpeechStream& stream, ChunkSource& source,
    const std::function<void(const std::string& bytes, int64_t frames_before)>& sink,
    const SessionOptions& options = {});

// The JSON of `ethead stream --report`: `settings` (the session's own: input,
// chunk_ms, ...) with the head's checkpoint and options, the device, the
// machine (CUDA devices, threads, LibTorch version), the summary and every
// window.
Json SessionReport(const TalkingHead& head, const SessionResult& result, Json settings);

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_STREAM_SESSION_H_
