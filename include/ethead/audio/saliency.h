// The emotion saliency profile of the paper's appendix ("Speech Processing"):
// on voiced frames (F0 > 0) take log F0, z-score it against a baseline mean
// and standard deviation of log F0 estimated over long-term speech (the
// utterance itself by default, or a speaker's statistics file), and take the
// absolute value; unvoiced frames get 0. PatchSaliency is the aggregation of
// "Emotion-Aware Audio Masking": the mean of the profile over the frames a Mel
// patch spans, broadcast along the frequency patches.
#ifndef ETHEAD_AUDIO_SALIENCY_H_
#define ETHEAD_AUDIO_SALIENCY_H_

#include <cstdint>
#include <string>
#include <vector>

#include "ethead/audio/mel.h"

namespace ethead::audio {

// Baseline statistics of natural-log F0 (F0 in Hz) over voiced frames.
struct LogF0Stats {
  double mean = 0.0;
  double std = 0.0;   // population standard deviation
  int64_t count = 0;  // voiced frames they came from
};

// Statistics of one F0 track (frames,) over its voiced frames.
LogF0Stats ComputeLogF0Stats(const std::vector<float>& f0);

// Pools statistics over many utterances of one speaker (long-term speech).
class LogF0StatsAccumulator {
 public:
  void Add(const std::vector<float>& f0);  // (frames,) Hz, 0 unvoiced
  LogF0Stats Get() const;

 private:
  int64_t count_ = 0;
  double sum_ = 0.0, sum_sq_ = 0.0;
};

// A speaker statistics file: {"log_f0_mean": m, "log_f0_std": s, "count": n}
// ("count" optional). Errors name the file and the bad key.
LogF0Stats LoadLogF0Stats(const std::string& path);
void SaveLogF0Stats(const std::string& path, const LogF0Stats& stats);

// |(log F0 - mean) / std| on voiced frames, 0 on unvoiced ones: (frames,).
// With no voiced frames, or a baseline std below 1e-6 (no measurable spread),
// every frame is 0.
std::vector<float> SaliencyProfile(const std::vector<float>& f0, const LogF0Stats& baseline);
// Same, with the utterance's own statistics as the baseline.
std::vector<float> SaliencyProfile(const std::vector<float>& f0);

// Patch scores for a Mel spectrogram (frames, n_mels) cut into patches of
// `patch_frames` frames with a time stride of `stride_frames`: time patch p
// spans frames [p * stride, p * stride + patch_frames) and gets the mean of
// `saliency` over them; the score is repeated over `freq_patches` columns.
// Returns (time_patches, freq_patches), time_patches =
// (frames - patch_frames) / stride + 1 (0 when frames < patch_frames).
FeatureMatrix PatchSaliency(const std::vector<float>& saliency, int64_t patch_frames,
                            int64_t stride_frames, int64_t freq_patches);

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_SALIENCY_H_
