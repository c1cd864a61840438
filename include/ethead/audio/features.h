// The audio front end as one facade: decode and resample a file, then compute
// the log-Mel spectrogram, F0, voicing probability and emotion saliency
// profile on one frame grid, and write them as an .npz. Also the job plan of
// the batch commands (`ethead features`, `embed`, `infer`): one file, or every
// audio file of a folder tree mirrored into an output tree (core/jobs.h runs it).
#ifndef ETHEAD_AUDIO_FEATURES_H_
#define ETHEAD_AUDIO_FEATURES_H_

#include <optional>
#include <string>
#include <vector>

#include "ethead/audio/f0.h"
#include "ethead/audio/mel.h"
#include "ethead/audio/saliency.h"
#include "ethead/core/jobs.h"

namespace ethead::audio {

struct SaliencyConfig {
  // Speaker statistics file (see LoadLogF0Stats); null: each utterance is its
  // own baseline.
  std::optional<std::string> stats_file;
  template <typename V>
  void Fields(V& v) {
    v("stats_file", stats_file);
  }
};

// configs/features.json: {"mel": {...}, "f0": {...}, "saliency": {...}}.
struct FeatureConfig {
  MelConfig mel;
  F0Config f0;
  SaliencyConfig saliency;
  template <typename V>
  void Fields(V& v) {
    v("mel", mel);
    v("f0", f0);
    v("saliency", saliency);
  }
  // Checks both parts, and that F0 and Mel share one frame grid (F0 runs at
  // mel.hop_length, and mel.center must be true).
  void Validate() const;
};

// All arrays share the frame axis: frame t is centred at t * hop / sample_rate s.
struct Features {
  FeatureMatrix mel;            // (frames, n_mels) log(mel + log_offset)
  std::vector<float> f0;        // (frames,) Hz, 0 unvoiced
  std::vector<float> voicing;   // (frames,) voicing probability
  std::vector<float> saliency;  // (frames,) |z(log F0)|, 0 unvoiced
  double frame_rate = 0.0;      // frames per second
};

class FeatureExtractor {
 public:
  explicit FeatureExtractor(const FeatureConfig& config);

  // From a mono signal (N,) at config.mel.sample_rate. Thread-safe.
  Features Compute(const std::vector<float>& signal) const;
  // Decodes and resamples `path` first; errors name the file.
  Features ComputeFile(const std::string& path) const;

  const FeatureConfig& config() const { return config_; }

 private:
  FeatureConfig config_;
  MelSpectrogram mel_;
  F0Tracker f0_;
  std::optional<LogF0Stats> speaker_stats_;
};

// Writes mel (frames, n_mels) float32, f0 / voicing / saliency (frames,)
// float32 and frame_rate () float64 to `path`, atomically.
void WriteFeaturesNpz(const std::string& path, const Features& features);

// `input` a file: one job to `output` (a .npz path, or a folder that gets
// <stem>.npz). `input` a folder: every speech file below it (by extension,
// audio/media.h's SpeechFileExtensions: audio, and the sound of video;
// recursively, sorted) to the same relative path under `output` with .npz; a
// clip under two extensions (clip.wav beside clip.mp4) once, from the first
// extension of that list.
std::vector<FileJob> PlanAudioJobs(const std::string& input, const std::string& output);

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_FEATURES_H_
