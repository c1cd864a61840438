#include "ethead/pipeline/stream_session.h"

#include <ATen/ATen.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <mutex>
#include <thread>

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/core/system_info.h"
#include "ethead/io/npy.h"

namespace ethead::pipeline {
namespace {

double Ms(StreamClock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return v[std::min(v.size() - 1, i)];
}

}  // namespace

// Shared by the source and its reader thread (which may outlive the source).
struct ChunkSource::State {
  double rate = 0;
  std::mutex mu;
  std::condition_variable cv;
  std::deque<Chunk> chunks;
  bool ended = false, started = false;
  std::string error;
  StreamClock::time_point end_time;

  void Put(Chunk c) {
    std::lock_guard<std::mutex> lock(mu);
    chunks.push_back(std::move(c));
    cv.notify_one();
  }
  void End(std::string why) {
    std::lock_guard<std::mutex> lock(mu);
    ended = true;
    error = std::move(why);
    end_time = StreamClock::now();
    cv.notify_one();
  }
  void ReadPcm(int fd, int64_t chunk_samples) {
    std::vector<unsigned char> buf(static_cast<size_t>(chunk_samples) * 2);
    size_t have = 0;  // bytes in buf (a chunk is complete at buf.size())
    int64_t total = 0;
    while (true) {
      const ssize_t got = ::read(fd, buf.data() + have, buf.size() - have);
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) return End(StrCat("reading standard input: ", std::strerror(errno)));
      have += static_cast<size_t>(got);
      total += got;
      const bool eof = got == 0;
      // Whole samples go on at once.
      const size_t whole = have / 2 * 2;
      if (whole > 0) {
        Chunk c;
        c.arrived = StreamClock::now();
        c.samples.resize(whole / 2);
        for (size_t i = 0; i < whole / 2; ++i) {
          const auto v = static_cast<int16_t>(buf[2 * i] | (buf[2 * i + 1] << 8));
          c.samples[i] = static_cast<float>(v) / 32768.0f;
        }
        std::memmove(buf.data(), buf.data() + whole, have - whole);
        have -= whole;
        Put(std::move(c));
      }
      if (eof) {
        if (have != 0)
          return End(StrCat("standard input ended mid-sample: ", total,
                            " bytes is not a whole number of 16-bit samples"));
        return End("");
      }
    }
  }
};

ChunkSource::ChunkSource(double rate) : state_(std::make_shared<State>()) { state_->rate = rate; }
ChunkSource::~ChunkSource() = default;

std::shared_ptr<ChunkSource> ChunkSource::Pcm(int fd, double rate, int64_t chunk_samples) {
  ETHEAD_CHECK(chunk_samples >= 1, "a chunk of ", chunk_samples, " samples");
  std::shared_ptr<ChunkSource> s(new ChunkSource(rate));
  std::thread([st = s->state_, fd, chunk_samples] { st->ReadPcm(fd, chunk_samples); }).detach();
  return s;
}

std::shared_ptr<ChunkSource> ChunkSource::Samples(std::vector<float> samples, double rate,
                                                  int64_t chunk_samples, bool realtime) {
  ETHEAD_CHECK(chunk_samples >= 1, "a chunk of ", chunk_samples, " samples");
  std::shared_ptr<ChunkSource> s(new ChunkSource(rate));
  std::thread([st = s->state_, x = std::move(samples), chunk_samples, rate, realtime] {
    const StreamClock::time_point t0 = StreamClock::now();
    for (size_t i = 0; i < x.size(); i += chunk_samples) {
      const size_t j = std::min(x.size(), i + static_cast<size_t>(chunk_samples));
      StreamClock::time_point at = StreamClock::now();
      if (realtime) {
        // Chunk [i, j) has arrived once its last sample has been spoken.
        at = t0 + std::chrono::duration_cast<StreamClock::duration>(
                      std::chrono::duration<double>(static_cast<double>(j) / rate));
        std::this_thread::sleep_until(at);
      }
      st->Put({std::vector<float>(x.begin() + i, x.begin() + j), at});
    }
    st->End("");
  }).detach();
  return s;
}

double ChunkSource::rate() const { return state_->rate; }

std::vector<ChunkSource::Chunk> ChunkSource::Take(bool* ended, std::string* error) {
  State& st = *state_;
  std::unique_lock<std::mutex> lock(st.mu);
  st.cv.wait(lock, [&] { return !st.chunks.empty() || st.ended; });
  std::vector<Chunk> out(std::make_move_iterator(st.chunks.begin()),
                         std::make_move_iterator(st.chunks.end()));
  st.chunks.clear();
  *ended = st.ended;
  *error = st.error;
  return out;
}

StreamClock::time_point ChunkSource::end_time() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->end_time;
}

std::string FramesJsonl(const StreamFrames& f, double fps) {
  std::string out;
  char num[32];
  auto list = [&](const at::Tensor& x, int64_t t) {
    const float* p = x.data_ptr<float>() + t * x.size(1);
    out += '[';
    for (int64_t i = 0; i < x.size(1); ++i) {
      std::snprintf(num, sizeof(num), i ? ",%.9g" : "%.9g", static_cast<double>(p[i]));
      out += num;
    }
    out += ']';
  };
  for (int64_t t = 0; t < f.frames(); ++t) {
    const int64_t i = f.first + t;
    std::snprintf(num, sizeof(num), "%.6f", static_cast<double>(i) / fps);
    out += "{\"frame\":" + std::to_string(i) + ",\"time\":" + num + ",\"exp\":";
    list(f.exp, t);
    out += ",\"jaw\":";
    list(f.jaw, t);
    out += ",\"neck\":";
    list(f.neck, t);
    out += "}\n";
  }
  return out;
}

std::string FramesNpy(const StreamFrames& f) {
  return io::EncodeNpy(at::cat({f.exp, f.jaw, f.neck}, 1).contiguous());
}

void WriteAll(int fd, const std::string& bytes, int64_t frames_before) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EPIPE)
      throw Error(StrCat("standard output was closed by its reader (EPIPE) after ", frames_before,
                         " complete frames; stopped"));
    if (n < 0) throw Error(StrCat("writing standard output: ", std::strerror(errno)));
    done += static_cast<size_t>(n);
  }
}

std::string WindowLine(const Json& w) {
  char line[256];
  std::snprintf(line, sizeof line,
                "window %lld: frames %lld-%lld, audio to %.2f s, received -> written %.1f ms, "
                "first frame's audio -> written %.1f ms\n",
                w["window"].get<long long>(), w["first_frame"].get<long long>(),
                w["first_frame"].get<long long>() + w["frames"].get<long long>() - 1,
                w["audio_s"].get<double>(), w["latency_ms"].get<double>(),
                w["first_frame_delay_ms"].get<double>());
  return line;
}

std::string SummaryLine(const Json& s, int64_t window_frames, double lookahead_ms) {
  char line[512];
  std::snprintf(line, sizeof line,
                "stream: %lld frames (%.2f s of audio) in %lld windows; received -> written: mean "
                "%.1f ms, p95 %.1f ms, max %.1f ms; first frame's audio -> written: median %.1f "
                "ms (floor %.0f ms: the %lld-frame window plus %.0f ms look-ahead)\n",
                s["frames"].get<long long>(), s["audio_s"].get<double>(),
                s["windows"].get<long long>(), s["latency_ms_mean"].get<double>(),
                s["latency_ms_p95"].get<double>(), s["latency_ms_max"].get<double>(),
                s["first_frame_delay_ms_p50"].get<double>(), s["floor_ms"].get<double>(),
                static_cast<long long>(window_frames), lookahead_ms);
  return line;
}

SessionResult RunSession(
    SpeechStream& stream, ChunkSource& source,
    const std::function<void(const std::string& bytes, int64_t frames_before)>& sink,
    const SessionOptions& options) {
  ETHEAD_CHECK(options.format == "jsonl" || options.format == "npy", "format: jsonl or npy, got '",
               options.format, "'");
  const double fps = stream.fps();
  const int64_t tw = stream.window();
  const double floor_ms = 1000.0 * static_cast<double>(stream.SamplesNeeded(0)) / kSpeechRate;
  // When the stream had reached each sample count (16 kHz samples).
  std::vector<std::pair<int64_t, StreamClock::time_point>> arrivals;
  auto arrived_at = [&](int64_t samples) {
    auto it = std::lower_bound(arrivals.begin(), arrivals.end(), samples,
                               [](const auto& a, int64_t s) { return a.first < s; });
    return it == arrivals.end() ? arrivals.back().second : it->second;
  };
  SessionResult r;
  std::vector<double> latencies, delays;
  bool ended = false;
  std::string error;
  StreamClock::time_point end_time;
  const StreamClock::time_point start = StreamClock::now();
  while (!stream.done()) {
    if (!ended) {
      for (ChunkSource::Chunk& c : source.Take(&ended, &error)) {
        stream.Push(source.rate(), c.samples.data(), static_cast<int64_t>(c.samples.size()));
        arrivals.emplace_back(stream.samples(), c.arrived);
      }
      if (ended && error.empty()) {
        end_time = source.end_time();
        stream.EndInput();  // drains the resampler
        arrivals.emplace_back(stream.samples(), end_time);
        ETHEAD_CHECK(stream.samples() > 0, "no audio: the input ended before its first sample");
      }
    }
    while (true) {
      const int64_t w = stream.frames_emitted() / tw;
      const StreamFrames f = stream.Pull(1);
      if (f.frames() == 0) break;
      sink(options.format == "jsonl" ? FramesJsonl(f, fps) : FramesNpy(f), r.frames);
      const StreamClock::time_point now = StreamClock::now();
      r.frames += f.frames();
      // Ready: the audio the window waited for had arrived (all of it, at the end).
      const int64_t needed = std::min(stream.SamplesNeeded(w), stream.samples());
      const bool at_end = stream.samples() < stream.SamplesNeeded(w);
      const StreamClock::time_point ready = at_end ? end_time : arrived_at(stream.SamplesNeeded(w));
      const StreamClock::time_point first_audio = arrived_at(
          std::min(stream.samples(), f.first * kSpeechRate / static_cast<int64_t>(fps) + 1));
      const double latency = Ms(now - ready), delay = Ms(now - first_audio);
      latencies.push_back(latency);
      delays.push_back(delay);
      const Json record = {
          {"window", w},           {"first_frame", f.first},
          {"frames", f.frames()},  {"audio_s", static_cast<double>(needed) / kSpeechRate},
          {"latency_ms", latency}, {"first_frame_delay_ms", delay},
          {"at_end", at_end}};
      r.windows.push_back(record);
      if (options.on_window) options.on_window(record);
    }
    // A broken input fails after the windows its whole samples completed.
    ETHEAD_CHECK(error.empty(), error, " (", r.frames, " complete frames written before it)");
  }
  double mean = 0;
  for (double l : latencies) mean += l / static_cast<double>(latencies.size());
  r.summary = {{"frames", r.frames},
               {"expected_frames", stream.total_frames()},
               {"windows", latencies.size()},
               {"audio_s", static_cast<double>(stream.samples()) / kSpeechRate},
               {"wall_s", Ms(StreamClock::now() - start) / 1000.0},
               {"latency_ms_mean", mean},
               {"latency_ms_p50", Percentile(latencies, 0.5)},
               {"latency_ms_p95", Percentile(latencies, 0.95)},
               {"latency_ms_max", Percentile(latencies, 1.0)},
               {"first_frame_delay_ms_p50", Percentile(delays, 0.5)},
               {"first_frame_delay_ms_max", Percentile(delays, 1.0)},
               {"floor_ms", floor_ms}};
  ETHEAD_CHECK(r.frames == stream.total_frames(), "stream: wrote ", r.frames, " frames, expected ",
               stream.total_frames());
  return r;
}

Json SessionReport(const TalkingHead& head, const SessionResult& result, Json settings) {
  const SystemInfo sys = CollectSystemInfo();
  settings["checkpoint"] = head.checkpoint();
  settings["options"] = ToJson(head.options());
  settings["device"] = ParseDevice(head.options().device).str();
  settings["cuda_devices"] = sys.cuda_devices;
  settings["threads"] = sys.threads;
  settings["torch"] = sys.torch_version;
  settings["summary"] = result.summary;
  settings["windows"] = result.windows;
  return settings;
}

}  // namespace ethead::pipeline
