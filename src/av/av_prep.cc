#include "ethead/av/av_prep.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "ethead/audio/mel.h"
#include "ethead/audio/saliency.h"
#include "ethead/av/av_cache.h"
#include "ethead/backbones/align.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/rates.h"
#include "ethead/data/protocols.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy.h"
#include "ethead/video/clip_audio.h"

namespace ethead::av {
namespace fs = std::filesystem;

namespace {

constexpr const char* kPrepMarker = "prep.json";
constexpr const char* kPrepFormat = "ethead-av-cache-prep";

struct Candidate {
  std::string name;  // relative path without extension
  std::string path;  // the video
  std::string rel;   // relative path with extension
  AvClipLabel label;
};

struct Skip {
  std::string file, reason;
};

// Runs fn(i) for i in [0, n) on `threads` workers; the first exception that
// is not an ethead::Error handled by fn is rethrown after all have stopped.
void ParallelFor(int64_t n, int64_t threads, const std::function<void(int64_t)>& fn) {
  threads = std::max<int64_t>(1, std::min(threads, n));
  std::atomic<int64_t> next{0};
  std::exception_ptr failure;
  std::mutex mu;
  auto work = [&] {
    for (int64_t i; (i = next.fetch_add(1)) < n;) {
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!failure) failure = std::current_exception();
        next = n;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int64_t t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

std::string ShardName(int64_t k) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "shards/shard_%05lld", static_cast<long long>(k));
  return buf;
}

// Mel/F0/saliency rows cut or padded (repeating the last row) to `rows`.
at::Tensor FitRows(const at::Tensor& x, int64_t rows) {
  const int64_t n = x.size(0);
  if (n == rows) return x.contiguous();
  if (n > rows) return x.narrow(0, 0, rows).contiguous();
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape[0] = rows - n;
  return at::cat({x, x.narrow(0, n - 1, 1).expand(shape)}, 0).contiguous();
}

// The settings a shard depends on (a resumed run must match them).
Json Settings(const AvPrepConfig& c) {
  Json s = ToJson(c);
  s.erase("compress");  // changes the bytes, not the content
  return s;
}

std::vector<Candidate> ListVideos(const std::string& input) {
  ETHEAD_CHECK(fs::is_directory(input), "input folder '", input, "' does not exist");
  std::vector<Candidate> out;
  const auto& exts = video::VideoFileExtensions();
  std::error_code ec;
  for (fs::recursive_directory_iterator
           it(input, fs::directory_options::follow_directory_symlink, ec),
       end;
       it != end; it.increment(ec)) {
    if (ec) break;
    if (!it->is_regular_file(ec)) continue;
    const std::string ext = io::LowerExtension(it->path().string());
    if (std::find(exts.begin(), exts.end(), ext) == exts.end()) continue;
    Candidate c;
    fs::path rel = it->path().lexically_relative(input);
    c.rel = rel.generic_string();
    rel.replace_extension();
    c.name = rel.generic_string();
    c.path = it->path().string();
    c.label = LabelAvClip(c.rel);
    out.push_back(std::move(c));
  }
  ETHEAD_CHECK(!ec, "listing folder '", input, "': ", ec.message());
  std::sort(out.begin(), out.end(),
            [](const Candidate& a, const Candidate& b) { return a.name < b.name; });
  for (size_t i = 1; i < out.size(); ++i)
    ETHEAD_CHECK(out[i].name != out[i - 1].name, input, ": two videos share the name '",
                 out[i].name, "' (", out[i - 1].rel, ", ", out[i].rel, ")");
  ETHEAD_CHECK(!out.empty(), "input folder '", input, "' holds no video files (", exts.size(),
               " extensions: .mp4, .mkv, .avi, .mov, .webm, .m4v)");
  return out;
}

// Refuses an output folder that is neither new, empty, nor a cache of the
// same settings; writes the marker of a new cache.
void PrepareOutput(const std::string& output, const Json& settings) {
  const fs::path marker = fs::path(output) / kPrepMarker;
  std::error_code ec;
  if (fs::exists(output, ec)) {
    ETHEAD_CHECK(fs::is_directory(output, ec), output, ": exists and is not a folder");
    if (fs::exists(marker, ec)) {
      Json m;
      try {
        m = Json::parse(io::ReadFile(marker.string()));
      } catch (const Json::exception& e) {
        ETHEAD_FAIL(marker.string(), ": not valid JSON (", e.what(), "); refusing to use '", output,
                    "'");
      }
      ETHEAD_CHECK(m.is_object() && m.value("format", "") == kPrepFormat, marker.string(),
                   ": not an ethead audio-visual cache marker; refusing to use '", output, "'");
      const Json old = m["settings"].flatten();
      const Json now = settings.flatten();  // named: items() does not extend its lifetime
      for (const auto& [key, value] : now.items()) {
        const Json prev = old.value(key, Json());
        std::string dotted = key.substr(1);
        std::replace(dotted.begin(), dotted.end(), '/', '.');
        ETHEAD_CHECK(prev == value, output, ": an audio-visual cache made with ", dotted, " = ",
                     prev.dump(), "; this run asks for ", value.dump(),
                     " (use another --output, or the same settings to resume)");
      }
      return;
    }
    ETHEAD_CHECK(fs::is_empty(output, ec), output,
                 ": exists, is not empty and is not an ethead audio-visual cache (no ", kPrepMarker,
                 "); refusing to write into it");
  }
  io::MakeDirs((fs::path(output) / "shards").string());
  io::WriteFileAtomic(marker.string(),
                      Json{{"format", kPrepFormat}, {"settings", settings}}.dump(2) + "\n");
}

struct ClipResult {
  bool ok = false;
  std::string reason;
  Json entry;  // the index's clip entry (without "shard")
  io::TensorMap arrays;
  double mel_sum = 0, mel_sum_sq = 0;
  int64_t mel_count = 0;
};

ClipResult ProcessClip(const Candidate& c, const AvPrepConfig& config,
                       const audio::FeatureExtractor& fe,
                       const std::optional<audio::LogF0Stats>& baseline) {
  ClipResult r;
  try {
    const video::FaceVideo v = video::ReadFaceVideo(c.path, config.video);
    const video::ClipAudio a = video::LoadClipAudio(c.path, config.front_end.mel.sample_rate);
    const audio::Features f =
        WithContext("audio of '" + c.path + "'", [&] { return fe.Compute(a.samples); });
    const int64_t t_audio = backbones::MotionFrames(static_cast<int64_t>(a.samples.size()),
                                                    config.front_end.mel.sample_rate);
    const int64_t t = std::min<int64_t>(v.frames.size(0), t_audio);
    ETHEAD_CHECK(t >= 1, c.path, ": too short (", v.frames.size(0), " video frames, ",
                 a.samples.size(), " audio samples: not one 40 ms frame of both)");
    if (std::abs(v.frames.size(0) - t_audio) > 12)
      spdlog::warn("{}: video has {} frames, audio {} (at 25 fps); both cut to {}", c.path,
                   v.frames.size(0), t_audio, t);
    const int64_t m = kMelPerVideoFrame * t;
    const std::vector<float> sal =
        baseline ? audio::SaliencyProfile(f.f0, *baseline) : audio::SaliencyProfile(f.f0);
    at::Tensor mel =
        at::from_blob(const_cast<float*>(f.mel.data.data()), {f.mel.rows, f.mel.cols}, at::kFloat);
    at::Tensor f0 = at::from_blob(const_cast<float*>(f.f0.data()),
                                  {static_cast<int64_t>(f.f0.size())}, at::kFloat);
    at::Tensor s = at::from_blob(const_cast<float*>(sal.data()), {static_cast<int64_t>(sal.size())},
                                 at::kFloat);
    mel = FitRows(mel, m).clone();
    r.arrays[c.name + "/frames"] = v.frames.narrow(0, 0, t).contiguous();
    r.arrays[c.name + "/mel"] = mel;
    r.arrays[c.name + "/f0"] = FitRows(f0, m).clone();
    r.arrays[c.name + "/saliency"] = FitRows(s, m).clone();
    const at::Tensor md = mel.to(at::kDouble);
    r.mel_sum = md.sum().item<double>();
    r.mel_sum_sq = (md * md).sum().item<double>();
    r.mel_count = mel.numel();
    r.entry = {
        {"name", c.name},
        {"speaker", c.label.speaker},
        {"emotion", c.label.emotion > 0 ? Json(c.label.emotion) : Json(nullptr)},
        {"frames", t},
        {"mel_frames", m},
        {"source", c.rel},
        {"audio", a.source.size() > 9 && a.source.compare(a.source.size() - 9, 9, " (ffmpeg)") == 0
                      ? "ffmpeg"
                      : "sidecar"},
        {"source_fps", v.source_fps},
        {"source_frames", v.source_frames}};
    if (config.video.crop == "detector") r.entry["detected_frames"] = v.detected;
    r.ok = true;
  } catch (const Error& e) {
    r.reason = e.what();
  }
  return r;
}

Json StatsJson(const audio::LogF0Stats& s) {
  return {{"log_f0_mean", s.mean}, {"log_f0_std", s.std}, {"count", s.count}};
}

}  // namespace

void AvPrepConfig::Validate() const {
  video.Validate();
  ETHEAD_CHECK(video.fps == kMotionFps, "video.fps: the cache is at ", kMotionFps, " fps, got ",
               video.fps);
  front_end.Validate();
  ETHEAD_CHECK(front_end.mel.sample_rate == kSpeechRate &&
                   front_end.mel.hop_length == audio::kDefaultHopLength,
               "front_end.mel: the cache needs 16 kHz and hop 160 (100 frames/s = 4 per video "
               "frame), got ",
               front_end.mel.sample_rate, " Hz, hop ", front_end.mel.hop_length);
  ETHEAD_CHECK(!front_end.saliency.stats_file,
               "front_end.saliency.stats_file: must be null; prep av "
               "computes the baselines itself (speakers = auto|none)");
  ETHEAD_CHECK(shard_clips >= 1, "shard_clips: expected >= 1, got ", shard_clips);
  ETHEAD_CHECK(speakers == "auto" || speakers == "none",
               "speakers: expected \"auto\" or \"none\", got \"", speakers, "\"");
}

AvClipLabel LabelAvClip(const std::string& relative_path) {
  AvClipLabel l;
  try {
    const data::RavdessName r = data::ParseRavdessName(relative_path);
    char buf[16];
    std::snprintf(buf, sizeof(buf), "Actor_%02d", r.actor);
    l.speaker = buf;
    l.emotion = r.emotion;
    return l;
  } catch (const Error&) {
  }
  const fs::path parent = fs::path(relative_path).parent_path();
  l.speaker = parent.generic_string();
  return l;
}

AvPrepSummary WriteAvCache(const std::string& input, const std::string& output,
                           const AvPrepConfig& config, int64_t threads) {
  config.Validate();
  const auto start = std::chrono::steady_clock::now();
  const std::vector<Candidate> all = ListVideos(input);
  const Json settings = Settings(config);
  PrepareOutput(output, settings);
  const audio::FeatureExtractor fe(config.front_end);
  AvPrepSummary summary;

  // Baselines: per speaker when every clip has one (and speakers = auto).
  const bool named = std::all_of(all.begin(), all.end(),
                                 [](const Candidate& c) { return !c.label.speaker.empty(); });
  summary.baseline = config.speakers == "auto" && named ? "speaker" : "clip";
  if (config.speakers == "auto" && !named)
    spdlog::info("prep av: the layout does not name every clip's speaker: per-clip baselines");
  std::vector<Skip> skipped;
  std::vector<Candidate> clips;
  std::map<std::string, audio::LogF0Stats> speakers;
  if (summary.baseline == "speaker") {
    // Pass 1: the log-F0 statistics of each speaker over all of its clips.
    const auto n = static_cast<int64_t>(all.size());
    std::vector<std::optional<audio::LogF0Stats>> stats(n);
    std::vector<std::string> reasons(n);
    Progress progress("prep av: speaker baselines", n, "clips");
    ParallelFor(n, threads, [&](int64_t i) {
      try {
        const video::ClipAudio a =
            video::LoadClipAudio(all[i].path, config.front_end.mel.sample_rate);
        const audio::Features f =
            WithContext("audio of '" + all[i].path + "'", [&] { return fe.Compute(a.samples); });
        stats[i] = audio::ComputeLogF0Stats(f.f0);
      } catch (const Error& e) {
        reasons[i] = e.what();
      }
      progress.Advance();
    });
    progress.Finish();
    // Pooled in clip order (deterministic): count, sum and sum of squares.
    std::map<std::string, std::array<double, 3>> pool;
    for (int64_t i = 0; i < n; ++i) {
      if (!stats[i]) {
        skipped.push_back({all[i].rel, reasons[i]});
        continue;
      }
      clips.push_back(all[i]);
      auto& p = pool[all[i].label.speaker];
      const double c = static_cast<double>(stats[i]->count);
      p[0] += c;
      p[1] += stats[i]->mean * c;
      p[2] += (stats[i]->std * stats[i]->std + stats[i]->mean * stats[i]->mean) * c;
    }
    for (const auto& [name, p] : pool) {
      audio::LogF0Stats s;
      s.count = static_cast<int64_t>(p[0]);
      if (p[0] > 0) {
        s.mean = p[1] / p[0];
        s.std = std::sqrt(std::max(0.0, p[2] / p[0] - s.mean * s.mean));
      }
      speakers[name] = s;
      if (s.count == 0)
        spdlog::warn("prep av: speaker '{}' has no voiced frames: its saliency is 0", name);
    }
  } else {
    clips = all;
  }

  // Pass 2: shards.
  const auto n = static_cast<int64_t>(clips.size());
  const int64_t shard_count = (n + config.shard_clips - 1) / config.shard_clips;
  Progress progress("prep av", n, "clips");
  std::vector<Json> records(shard_count);
  for (int64_t k = 0; k < shard_count; ++k) {
    const int64_t lo = k * config.shard_clips, hi = std::min(n, lo + config.shard_clips);
    const std::string shard = ShardName(k);
    Json fingerprint = {{"settings", settings}, {"baseline", summary.baseline}};
    Json planned = Json::array();
    for (int64_t i = lo; i < hi; ++i) {
      Json p = {{"name", clips[i].name}, {"source", clips[i].rel}};
      if (summary.baseline == "speaker")
        p["baseline"] = StatsJson(speakers[clips[i].label.speaker]);
      planned.push_back(p);
    }
    fingerprint["clips"] = planned;
    const fs::path record_path = fs::path(output) / (shard + ".json");
    const fs::path npz_path = fs::path(output) / (shard + ".npz");
    std::error_code ec;
    if (fs::is_regular_file(record_path, ec)) {
      try {
        Json rec = Json::parse(io::ReadFile(record_path.string()));
        const int64_t bytes = rec.value("bytes", int64_t{-1});
        const bool npz_ok = rec.value("clips", Json::array()).empty()
                                ? true
                                : fs::is_regular_file(npz_path, ec) &&
                                      static_cast<int64_t>(fs::file_size(npz_path, ec)) == bytes;
        if (rec.value("fingerprint", Json()) == fingerprint && npz_ok) {
          records[k] = std::move(rec);
          ++summary.shards_reused;
          progress.Advance(hi - lo);
          continue;
        }
      } catch (const std::exception& e) {
        spdlog::warn("{}: unreadable shard record ({}), rewriting the shard", record_path.string(),
                     e.what());
      }
    }
    std::vector<ClipResult> results(hi - lo);
    ParallelFor(hi - lo, threads, [&](int64_t j) {
      const Candidate& c = clips[lo + j];
      std::optional<audio::LogF0Stats> base;
      if (summary.baseline == "speaker") base = speakers[c.label.speaker];
      results[j] = ProcessClip(c, config, fe, base);
      progress.Advance();
    });
    io::TensorMap arrays;
    Json rec = {{"fingerprint", fingerprint}, {"clips", Json::array()}, {"skipped", Json::array()}};
    double sum = 0, sum_sq = 0;
    int64_t count = 0;
    for (int64_t j = 0; j < hi - lo; ++j) {
      ClipResult& r = results[j];
      if (!r.ok) {
        rec["skipped"].push_back({{"file", clips[lo + j].rel}, {"reason", r.reason}});
        continue;
      }
      r.entry["shard"] = shard + ".npz";
      rec["clips"].push_back(r.entry);
      for (auto& [key, value] : r.arrays) arrays[key] = value;
      sum += r.mel_sum;
      sum_sq += r.mel_sum_sq;
      count += r.mel_count;
    }
    int64_t bytes = 0;
    if (!arrays.empty()) {
      io::WriteNpz(npz_path.string(), arrays, config.compress);
      bytes = static_cast<int64_t>(fs::file_size(npz_path));
    }
    rec["bytes"] = bytes;
    rec["mel_sum"] = sum;
    rec["mel_sum_sq"] = sum_sq;
    rec["mel_count"] = count;
    io::WriteFileAtomic(record_path.string(), rec.dump(1) + "\n");
    records[k] = std::move(rec);
    ++summary.shards_written;
  }
  progress.Finish();

  // The index, last.
  Json index = {{"format", kAvCacheFormat},
                {"version", kAvCacheVersion},
                {"fps", 25},
                {"sample_rate", config.front_end.mel.sample_rate},
                {"face_size", config.video.face_size},
                {"crop", config.video.crop},
                {"front_end", ToJson(config.front_end)},
                {"baseline", summary.baseline},
                {"clips", Json::array()},
                {"shards", Json::array()},
                {"skipped", Json::array()},
                {"speakers", Json::object()}};
  for (const Skip& s : skipped)
    index["skipped"].push_back({{"file", s.file}, {"reason", s.reason}});
  double sum = 0, sum_sq = 0, count = 0;
  for (int64_t k = 0; k < shard_count; ++k) {
    const Json& rec = records[k];
    for (const auto& c : rec["clips"]) index["clips"].push_back(c);
    for (const auto& s : rec["skipped"]) index["skipped"].push_back(s);
    if (!rec["clips"].empty())
      index["shards"].push_back({{"file", ShardName(k) + ".npz"},
                                 {"clips", rec["clips"].size()},
                                 {"bytes", rec["bytes"]}});
    sum += rec["mel_sum"].get<double>();
    sum_sq += rec["mel_sum_sq"].get<double>();
    count += rec["mel_count"].get<double>();
  }
  for (const auto& [name, s] : speakers) index["speakers"][name] = StatsJson(s);
  summary.clips = static_cast<int64_t>(index["clips"].size());
  summary.skipped = static_cast<int64_t>(index["skipped"].size());
  for (const auto& s : index["skipped"])
    spdlog::warn("prep av: skipped {}: {}", s["file"].get<std::string>(),
                 s["reason"].get<std::string>());
  ETHEAD_CHECK(summary.clips > 0, input, ": none of the ", all.size(),
               " videos could be prepared (reasons above); no index written to '", output, "'");
  const double mean = sum / count;
  index["mel_mean"] = mean;
  index["mel_std"] = std::sqrt(std::max(1e-12, sum_sq / count - mean * mean));
  io::WriteFileAtomic((fs::path(output) / "index.json").string(), index.dump(1) + "\n");
  summary.elapsed_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace ethead::av
