#include "ethead/audio/features.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "ethead/audio/decode.h"
#include "ethead/audio/media.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::audio {
namespace fs = std::filesystem;

void FeatureConfig::Validate() const {
  mel.Validate();
  f0.Validate();
  ETHEAD_CHECK(mel.center,
               "mel.center = false: the features need center = true so that frame "
               "t of the Mel spectrogram and of F0 are both centred at t * hop");
  ETHEAD_CHECK(f0.max_hz <= mel.sample_rate / 2.0, "f0.max_hz = ", f0.max_hz,
               ": expected <= mel.sample_rate / 2 = ", mel.sample_rate / 2.0);
  if (saliency.stats_file)
    ETHEAD_CHECK(!saliency.stats_file->empty(), "saliency.stats_file: empty path (use null)");
}

namespace {
// F0, voicing and saliency share the Mel frame grid: F0's hop is mel's.
F0Config OnMelGrid(F0Config f0, const MelConfig& mel) {
  f0.hop_length = mel.hop_length;
  return f0;
}
}  // namespace

FeatureExtractor::FeatureExtractor(const FeatureConfig& config)
    : config_((config.Validate(), config)),
      mel_(config.mel),
      f0_(OnMelGrid(config.f0, config.mel), config.mel.sample_rate) {
  config_.f0.hop_length = config_.mel.hop_length;
  if (config_.saliency.stats_file) speaker_stats_ = LoadLogF0Stats(*config_.saliency.stats_file);
}

Features FeatureExtractor::Compute(const std::vector<float>& signal) const {
  Features out;
  out.mel = mel_.Compute(signal);
  F0Track track = f0_.Compute(signal);
  ETHEAD_CHECK(static_cast<int64_t>(track.f0.size()) == out.mel.rows, "internal: F0 frames ",
               track.f0.size(), " != Mel frames ", out.mel.rows);
  out.saliency =
      speaker_stats_ ? SaliencyProfile(track.f0, *speaker_stats_) : SaliencyProfile(track.f0);
  out.f0 = std::move(track.f0);
  out.voicing = std::move(track.voicing);
  out.frame_rate = double(config_.mel.sample_rate) / config_.mel.hop_length;
  return out;
}

Features FeatureExtractor::ComputeFile(const std::string& path) const {
  const std::vector<float> signal = LoadSpeechFile(path, config_.mel.sample_rate);
  return WithContext("computing features of '" + path + "'", [&] { return Compute(signal); });
}

std::vector<FileJob> PlanAudioJobs(const std::string& input, const std::string& output) {
  std::error_code ec;
  ETHEAD_CHECK(fs::exists(input, ec), "input '", input, "' does not exist");
  io::CheckNoAlias(output, {input});
  std::vector<FileJob> jobs;
  if (!fs::is_directory(input, ec)) {
    io::CheckInputFile(input);
    std::string out = output;
    if (fs::is_directory(output, ec) || (!output.empty() && output.back() == '/')) {
      io::CheckOutputFolder(output);
      out = (fs::path(output) / fs::path(input).stem()).string() + ".npz";
    } else {
      io::CheckOutputFile(output);
    }
    jobs.push_back({input, out});
    return jobs;
  }
  ETHEAD_CHECK(!fs::exists(output, ec) || fs::is_directory(output, ec), "input '", input,
               "' is a folder, so output '", output, "' must be a folder too");
  io::CheckOutputFolder(output);
  // Symlinked folders are followed, each real folder once (io::ListFiles);
  // the output mirrors the path below `input` as listed.
  // A clip held twice (clip.wav beside clip.mp4) is read from the file of
  // the first extension of SpeechFileExtensions: libsndfile's before ffmpeg's.
  const std::vector<std::string>& exts = SpeechFileExtensions();
  auto rank = [&](const std::string& f) {
    return std::find(exts.begin(), exts.end(), io::LowerExtension(f)) - exts.begin();
  };
  std::map<std::string, std::string> by_output;  // output -> input
  int64_t doubles = 0;
  for (const std::string& file : io::ListFiles(input, exts)) {
    fs::path rel = fs::path(file).lexically_relative(input);
    rel.replace_extension(".npz");
    const std::string out = (fs::path(output) / rel).string();
    auto [it, fresh] = by_output.emplace(out, file);
    if (!fresh) {
      ++doubles;
      if (rank(file) < rank(it->second)) it->second = file;
    }
  }
  if (doubles > 0)
    spdlog::info(
        "'{}': {} clip(s) found under two extensions (clip.wav and clip.mp4, say); "
        "each is read from the first of them in SpeechFileExtensions' order",
        input, doubles);
  for (const auto& [out, file] : by_output) jobs.push_back({file, out});
  std::sort(jobs.begin(), jobs.end(),
            [](const FileJob& a, const FileJob& b) { return a.input < b.input; });
  ETHEAD_CHECK(!jobs.empty(), "folder '", input, "' holds no audio files");
  return jobs;
}

}  // namespace ethead::audio
