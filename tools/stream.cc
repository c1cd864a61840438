// ethead stream: speech on standard input -> FLAME frames on standard output as
// they are generated, window by window (pipeline::StreamingTalkingHead).
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "commands.h"
#include "ethead/audio/decode.h"
#include "ethead/audio/stream_resample.h"
#include "ethead/core/config.h"
#include "ethead/core/config_args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/core/system_info.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy.h"
#include "ethead/io/output_policy.h"
#include "ethead/pipeline/streaming.h"

namespace ethead::tools {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

// Chunks of audio with the time they arrived, from a reader thread (so the
// arrival times are the input's, not when the generator got round to them).
struct Chunk {
  std::vector<float> samples;  // at the input's rate
  Clock::time_point arrived;
};

class AudioReader {
 public:
  // Raw 16-bit little-endian mono PCM from file descriptor 0.
  static std::shared_ptr<AudioReader> Pcm(int64_t chunk_samples) {
    auto r = std::shared_ptr<AudioReader>(new AudioReader());
    std::thread([r, chunk_samples] { r->ReadPcm(chunk_samples); }).detach();
    return r;
  }
  // A decoded file, in chunks, at the pace of its audio when `realtime`.
  static std::shared_ptr<AudioReader> Samples(std::vector<float> samples, int64_t chunk_samples,
                                              double rate, bool realtime) {
    auto r = std::shared_ptr<AudioReader>(new AudioReader());
    std::thread([r, s = std::move(samples), chunk_samples, rate, realtime] {
      const Clock::time_point t0 = Clock::now();
      for (size_t i = 0; i < s.size(); i += chunk_samples) {
        const size_t j = std::min(s.size(), i + static_cast<size_t>(chunk_samples));
        Clock::time_point at = Clock::now();
        if (realtime) {
          // Chunk [i, j) has arrived once its last sample has been spoken.
          at = t0 + std::chrono::duration_cast<Clock::duration>(
                        std::chrono::duration<double>(static_cast<double>(j) / rate));
          std::this_thread::sleep_until(at);
        }
        r->Put({std::vector<float>(s.begin() + i, s.begin() + j), at});
      }
      r->End("");
    }).detach();
    return r;
  }

  // Waits for at least one chunk or the end; returns the chunks so far.
  // `ended`/`error` tell whether the input is over and why it failed.
  std::vector<Chunk> Take(bool* ended, std::string* error) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return !chunks_.empty() || ended_; });
    std::vector<Chunk> out(std::make_move_iterator(chunks_.begin()),
                           std::make_move_iterator(chunks_.end()));
    chunks_.clear();
    *ended = ended_;
    *error = error_;
    return out;
  }
  Clock::time_point end_time() {
    std::lock_guard<std::mutex> lock(mu_);
    return end_time_;
  }

 private:
  AudioReader() = default;
  void Put(Chunk c) {
    std::lock_guard<std::mutex> lock(mu_);
    chunks_.push_back(std::move(c));
    cv_.notify_one();
  }
  void End(std::string error) {
    std::lock_guard<std::mutex> lock(mu_);
    ended_ = true;
    error_ = std::move(error);
    end_time_ = Clock::now();
    cv_.notify_one();
  }
  void ReadPcm(int64_t chunk_samples) {
    std::vector<unsigned char> buf(static_cast<size_t>(chunk_samples) * 2);
    size_t have = 0;  // bytes in buf (a chunk is complete at buf.size())
    int64_t total = 0;
    while (true) {
      const ssize_t got = ::read(0, buf.data() + have, buf.size() - have);
      if (got < 0 && errno == EINTR) continue;
      if (got < 0) return End(StrCat("reading standard input: ", std::strerror(errno)));
      have += static_cast<size_t>(got);
      total += got;
      const bool eof = got == 0;
      // Whole samples go on at once (a pipe gives what it has).
      const size_t whole = have / 2 * 2;
      if (whole > 0) {
        Chunk c;
        c.arrived = Clock::now();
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

  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Chunk> chunks_;
  bool ended_ = false;
  std::string error_;
  Clock::time_point end_time_;
};

// Writes all of `bytes` to standard output; a reader that closed the pipe
// (EPIPE, SIGPIPE ignored) or any other failure is an ethead::Error.
void WriteOut(const std::string& bytes, int64_t frames_before) {
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(1, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EPIPE)
      throw Error(StrCat("standard output was closed by its reader (EPIPE) after ", frames_before,
                         " complete frames; stopped"));
    if (n < 0) throw Error(StrCat("writing standard output: ", std::strerror(errno)));
    done += static_cast<size_t>(n);
  }
}

std::string Jsonl(const pipeline::StreamFrames& f, double fps) {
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

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  return v[std::min(v.size() - 1, i)];
}

}  // namespace

int StreamMain(int argc, char** argv) {
  std::string checkpoint, input = "-", format = "jsonl", report;
  double rate = 0, chunk_ms = 20;
  bool realtime = false, quiet = false;
  ArgParser args(
      "ethead stream",
      "stream --checkpoint <run> [--input -|file] [--rate 16000] [--format jsonl|npy] "
      "[--sampler ddpm|ddim] [--steps N] [--seed S] [--device D] [--chunk-ms MS] [options]",
      "Reads speech while it arrives and writes FLAME frames to standard output as soon as "
      "each 32-frame window (1.28 s) is generated: raw 16-bit little-endian mono PCM from "
      "standard input (--input -, the default; at --rate Hz, resampled to 16 kHz), or an "
      "audio file (decoded, resampled, and fed in --chunk-ms chunks; --realtime paces them "
      "as the audio plays). --format jsonl: one line per frame {\"frame\", \"time\", \"exp\" "
      "[50], \"jaw\" [3], \"neck\" [3]} (axis-angle, radians); npy: one complete .npy array "
      "(k, 56) float32 per window (exp 50, jaw 3, neck 3), back to back (numpy.load reads "
      "them one after the other from the stream). Output is flushed per window. Standard "
      "error gets each window's latency (audio received -> frames written) and a summary; "
      "--report writes them as JSON. The same seed and sampler give the frames of `ethead "
      "infer` where the features allow (docs/streaming.md).");
  args.AddString("checkpoint", &checkpoint, "run folder or checkpoint folder", true);
  args.AddString("input", &input, "- (raw PCM on standard input, the default) or an audio file");
  args.AddDouble("rate", &rate, "sample rate of raw PCM in Hz (default 16000; others resampled)");
  args.AddString("format", &format, "jsonl (default) | npy");
  args.AddDouble("chunk-ms", &chunk_ms,
                 "samples read at a time, in ms of audio (default 20; files and raw PCM)");
  args.AddFlag("realtime", &realtime, "feed a file's chunks at the pace of its audio");
  args.AddString("report", &report, "also write the latencies and settings as JSON");
  args.AddFlag("summary-only", &quiet, "no per-window lines on standard error, the summary only");
  ConfigArgs<pipeline::StreamingOptions> cfg(args);
  cfg.Option("device", "device", "auto | cpu | cuda[:N]");
  cfg.Option("sampler", "sampler.kind", "ddpm (all steps) | ddim");
  cfg.Option("steps", "sampler.sampling_steps", "DDIM sampling steps; 0: all");
  cfg.Option("eta", "sampler.eta", "DDIM stochasticity: 0 deterministic, 1 DDPM-like");
  cfg.Option("border-blend", "sampler.border_blend",
             "blend each window's first N frames onto the frames it continues (0: off)");
  cfg.Option("seed", "seed", "noise seed (the seed of `ethead infer`'s first utterance)");
  cfg.Option("context-ms", "context_ms", "audio before a window its features see (default 5000)");
  cfg.Option("lookahead-ms", "lookahead_ms",
             "audio past a window's end waited for before it is generated (default 0)");
  cfg.Flag("no-warmup", "warmup", false,
           "on CUDA, capture the graphs during the first windows instead of before");
  cfg.Flag("bf16", "execution.bf16", true, "run the denoisers in bfloat16 on CUDA");
  cfg.Flag("no-cuda-graphs", "execution.cuda_graphs", false,
           "run the denoiser eagerly on CUDA (no graphs)");
  cfg.Flag("host-noise", "execution.host_noise", true,
           "draw the noise on the CPU: a seed gives the same noise on every device");
  args.SetEpilog(
      "examples:\n"
      "  arecord -f S16_LE -r 16000 -c 1 | ethead stream --checkpoint runs/tiny > frames.jsonl\n"
      "  sox speech.wav -t raw -e signed -b 16 -c 1 -r 16000 - | \\\n"
      "      ethead stream --checkpoint runs/paper --sampler ddim --steps 25 --device cuda\n"
      "  ethead stream --checkpoint runs/tiny --input speech.wav --realtime --report lat.json\n");
  if (!args.Parse(argc, argv)) return 0;
  pipeline::StreamingOptions o = cfg.Resolve();
  // Every argument checked before the model loads or a byte is read.
  ETHEAD_CHECK(format == "jsonl" || format == "npy", "--format: jsonl or npy, got '", format, "'");
  ETHEAD_CHECK(std::isfinite(chunk_ms) && chunk_ms >= 1.0 / 16 && chunk_ms <= 60000, "--chunk-ms ",
               chunk_ms, " is outside [0.0625, 60000] ms");
  const bool raw = input == "-";
  ETHEAD_CHECK(raw || rate == 0, "--rate ", rate,
               ": a file's header gives its rate; --rate is for raw PCM on standard input");
  ETHEAD_CHECK(!realtime || !raw, "--realtime paces a file; raw PCM arrives at its own pace");
  if (rate == 0) rate = audio::kSpeechRate;
  ETHEAD_CHECK(std::isfinite(rate) && rate >= 1000 && rate <= 768000, "--rate ", rate,
               " Hz is outside [1000, 768000] Hz");
  if (!report.empty()) io::CheckOutputFile(report);
  ETHEAD_CHECK(isatty(1) == 0 || format == "jsonl",
               "--format npy: standard output is a terminal; redirect it to a file or a pipe");
  // A reader that goes away is reported as an error, not a silent kill.
  std::signal(SIGPIPE, SIG_IGN);

  // A file is decoded (and so checked) before the model loads; reading and
  // pacing start once the stream is ready, so load time is no window's latency.
  std::vector<float> file_samples;
  if (!raw)
    file_samples =
        WithContext("'" + input + "'", [&] { return audio::LoadAudio(input, audio::kSpeechRate); });
  pipeline::StreamingTalkingHead head(checkpoint, o);
  std::shared_ptr<AudioReader> reader =
      raw ? AudioReader::Pcm(std::max<int64_t>(1, std::llround(chunk_ms * rate / 1000.0)))
          : AudioReader::Samples(std::move(file_samples),
                                 std::max<int64_t>(1, std::llround(chunk_ms * 16.0)),
                                 audio::kSpeechRate, realtime);
  std::unique_ptr<audio::StreamingResampler> resampler;
  if (raw && rate != audio::kSpeechRate)
    resampler = std::make_unique<audio::StreamingResampler>(rate, audio::kSpeechRate);
  const double fps = head.config().features.fps;
  const int64_t tw = head.window();
  const double floor_ms = 1000.0 * (static_cast<double>(tw) / fps + o.lookahead_ms / 1000.0);

  // When the stream had reached each sample count (16 kHz samples).
  std::vector<std::pair<int64_t, Clock::time_point>> arrivals;
  auto arrived_at = [&](int64_t samples) {
    auto it = std::lower_bound(arrivals.begin(), arrivals.end(), samples,
                               [](const auto& a, int64_t s) { return a.first < s; });
    return it == arrivals.end() ? arrivals.back().second : it->second;
  };
  nlohmann::json windows = nlohmann::json::array();
  std::vector<double> latencies, delays;
  int64_t written = 0;
  bool ended = false;
  std::string error;
  Clock::time_point end_time;
  const Clock::time_point start = Clock::now();
  while (!head.done()) {
    if (!ended) {
      for (Chunk& c : reader->Take(&ended, &error)) {
        std::vector<float> s =
            resampler ? resampler->Push(c.samples.data(), c.samples.size()) : std::move(c.samples);
        head.Push(s.data(), static_cast<int64_t>(s.size()));
        arrivals.emplace_back(head.samples(), c.arrived);
      }
      if (ended && error.empty()) {
        end_time = reader->end_time();
        if (resampler) {
          const std::vector<float> s = resampler->Finish();
          head.Push(s.data(), static_cast<int64_t>(s.size()));
        }
        arrivals.emplace_back(head.samples(), end_time);
        ETHEAD_CHECK(head.samples() > 0, "no audio: the input ended before its first sample");
        head.EndInput();
      }
    }
    while (true) {
      const int64_t w = head.frames_emitted() / tw;
      const pipeline::StreamFrames f = head.Pull(1);
      if (f.frames() == 0) break;
      WriteOut(format == "jsonl" ? Jsonl(f, fps)
                                 : io::EncodeNpy(at::cat({f.exp, f.jaw, f.neck}, 1).contiguous()),
               written);
      const Clock::time_point now = Clock::now();
      written += f.frames();
      // Ready: the audio the window waited for had arrived (all of it, at the end).
      const int64_t needed = std::min(head.SamplesNeeded(w), head.samples());
      const Clock::time_point ready =
          head.samples() >= head.SamplesNeeded(w) ? arrived_at(head.SamplesNeeded(w)) : end_time;
      const Clock::time_point first_audio = arrived_at(
          std::min(head.samples(), f.first * kSpeechRate / static_cast<int64_t>(fps) + 1));
      const double latency = Ms(now - ready), delay = Ms(now - first_audio);
      latencies.push_back(latency);
      delays.push_back(delay);
      windows.push_back({{"window", w},
                         {"first_frame", f.first},
                         {"frames", f.frames()},
                         {"audio_s", static_cast<double>(needed) / audio::kSpeechRate},
                         {"latency_ms", latency},
                         {"first_frame_delay_ms", delay},
                         {"at_end", head.samples() < head.SamplesNeeded(w)}});
      if (!quiet)
        std::fprintf(stderr,
                     "window %lld: frames %lld-%lld, audio to %.2f s, received -> written %.1f "
                     "ms, first frame's audio -> written %.1f ms\n",
                     static_cast<long long>(w), static_cast<long long>(f.first),
                     static_cast<long long>(f.first + f.frames() - 1),
                     static_cast<double>(needed) / audio::kSpeechRate, latency, delay);
    }
    // A broken input fails after the windows its whole samples completed.
    ETHEAD_CHECK(error.empty(), error, " (", written, " complete frames written before it)");
  }
  const double wall_s = Ms(Clock::now() - start) / 1000.0;
  const double audio_s = static_cast<double>(head.samples()) / audio::kSpeechRate;
  double mean = 0;
  for (double l : latencies) mean += l / static_cast<double>(latencies.size());
  nlohmann::json summary = {{"frames", written},
                            {"expected_frames", head.total_frames()},
                            {"windows", latencies.size()},
                            {"audio_s", audio_s},
                            {"wall_s", wall_s},
                            {"latency_ms_mean", mean},
                            {"latency_ms_p50", Percentile(latencies, 0.5)},
                            {"latency_ms_p95", Percentile(latencies, 0.95)},
                            {"latency_ms_max", Percentile(latencies, 1.0)},
                            {"first_frame_delay_ms_p50", Percentile(delays, 0.5)},
                            {"first_frame_delay_ms_max", Percentile(delays, 1.0)},
                            {"floor_ms", floor_ms}};
  std::fprintf(stderr,
               "stream: %lld frames (%.2f s of audio) in %lld windows; received -> written: mean "
               "%.1f ms, p95 %.1f ms, max %.1f ms; first frame's audio -> written: median %.1f "
               "ms (floor %.0f ms: the %lld-frame window plus %.0f ms look-ahead)\n",
               static_cast<long long>(written), audio_s, static_cast<long long>(latencies.size()),
               mean, Percentile(latencies, 0.95), Percentile(latencies, 1.0),
               Percentile(delays, 0.5), floor_ms, static_cast<long long>(tw), o.lookahead_ms);
  ETHEAD_CHECK(written == head.total_frames(), "stream: wrote ", written, " frames, expected ",
               head.total_frames());
  if (!report.empty()) {
    const SystemInfo sys = CollectSystemInfo();
    nlohmann::json j = {{"checkpoint", head.checkpoint()},
                        {"options", ToJson(o)},
                        {"device", ParseDevice(o.device).str()},
                        {"cuda_devices", sys.cuda_devices},
                        {"threads", sys.threads},
                        {"torch", sys.torch_version},
                        {"input", input},
                        {"chunk_ms", chunk_ms},
                        {"realtime", realtime},
                        {"format", format},
                        {"summary", summary},
                        {"windows", windows}};
    io::WriteFileAtomic(report, j.dump(2) + "\n");
  }
  return 0;
}

}  // namespace ethead::tools
