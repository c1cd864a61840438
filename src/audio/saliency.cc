#include "ethead/audio/saliency.h"

#include <cmath>

#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"

namespace ethead::audio {
namespace {
constexpr double kMinLogF0Std = 1e-6;
}  // namespace

void LogF0StatsAccumulator::Add(const std::vector<float>& f0) {
  for (float f : f0) {
    if (!(f > 0)) continue;
    const double l = std::log(double(f));
    ++count_;
    sum_ += l;
    sum_sq_ += l * l;
  }
}

LogF0Stats LogF0StatsAccumulator::Get() const {
  LogF0Stats s;
  s.count = count_;
  if (count_ == 0) return s;
  s.mean = sum_ / count_;
  s.std = std::sqrt(std::max(0.0, sum_sq_ / count_ - s.mean * s.mean));
  return s;
}

LogF0Stats ComputeLogF0Stats(const std::vector<float>& f0) {
  // Two passes: exact mean first, then the spread around it.
  LogF0Stats s;
  for (float f : f0)
    if (f > 0) {
      s.mean += std::log(double(f));
      ++s.count;
    }
  if (s.count == 0) return s;
  s.mean /= s.count;
  double ss = 0.0;
  for (float f : f0)
    if (f > 0) {
      const double d = std::log(double(f)) - s.mean;
      ss += d * d;
    }
  s.std = std::sqrt(ss / s.count);
  return s;
}

LogF0Stats LoadLogF0Stats(const std::string& path) {
  return WithContext("reading speaker F0 statistics '" + path + "'", [&] {
    const Json j = LoadJsonFile(path);
    ETHEAD_CHECK(j.is_object(), "expected a JSON object");
    for (auto it = j.begin(); it != j.end(); ++it)
      ETHEAD_CHECK(it.key() == "log_f0_mean" || it.key() == "log_f0_std" || it.key() == "count",
                   "unknown key '", it.key(), "' (known: log_f0_mean, log_f0_std, count)");
    LogF0Stats s;
    for (const char* key : {"log_f0_mean", "log_f0_std"}) {
      ETHEAD_CHECK(j.contains(key) && j[key].is_number(), "'", key,
                   "' must be present and a number");
    }
    s.mean = j["log_f0_mean"].get<double>();
    s.std = j["log_f0_std"].get<double>();
    ETHEAD_CHECK(std::isfinite(s.mean), "log_f0_mean = ", s.mean, ": expected a finite number");
    ETHEAD_CHECK(std::isfinite(s.std) && s.std > 0, "log_f0_std = ", s.std,
                 ": expected a positive number");
    if (j.contains("count")) {
      ETHEAD_CHECK(j["count"].is_number_integer(), "'count' must be an integer");
      s.count = j["count"].get<int64_t>();
    }
    return s;
  });
}

void SaveLogF0Stats(const std::string& path, const LogF0Stats& stats) {
  Json j = {{"log_f0_mean", stats.mean}, {"log_f0_std", stats.std}, {"count", stats.count}};
  io::WriteFileAtomic(path, j.dump(2) + "\n");
}

std::vector<float> SaliencyProfile(const std::vector<float>& f0, const LogF0Stats& baseline) {
  std::vector<float> s(f0.size(), 0.0f);
  // A spread below 1e-6 in log F0 (a millionth of the pitch) is rounding, not
  // prosody: dividing by it would turn rounding noise into unit deviations.
  if (!(baseline.std > kMinLogF0Std) || !std::isfinite(baseline.mean)) return s;
  for (size_t t = 0; t < f0.size(); ++t) {
    if (!(f0[t] > 0)) continue;
    s[t] = static_cast<float>(std::abs((std::log(double(f0[t])) - baseline.mean) / baseline.std));
  }
  return s;
}

std::vector<float> SaliencyProfile(const std::vector<float>& f0) {
  return SaliencyProfile(f0, ComputeLogF0Stats(f0));
}

FeatureMatrix PatchSaliency(const std::vector<float>& saliency, int64_t patch_frames,
                            int64_t stride_frames, int64_t freq_patches) {
  ETHEAD_CHECK(patch_frames >= 1, "patch saliency: patch_frames must be >= 1, got ", patch_frames);
  ETHEAD_CHECK(stride_frames >= 1, "patch saliency: stride_frames must be >= 1, got ",
               stride_frames);
  ETHEAD_CHECK(freq_patches >= 1, "patch saliency: freq_patches must be >= 1, got ", freq_patches);
  const int64_t frames = static_cast<int64_t>(saliency.size());
  const int64_t n = frames < patch_frames ? 0 : (frames - patch_frames) / stride_frames + 1;
  FeatureMatrix out{n, freq_patches, std::vector<float>(static_cast<size_t>(n * freq_patches))};
  for (int64_t p = 0; p < n; ++p) {
    double sum = 0.0;
    for (int64_t t = p * stride_frames; t < p * stride_frames + patch_frames; ++t)
      sum += saliency[t];
    const float mean = static_cast<float>(sum / patch_frames);
    for (int64_t q = 0; q < freq_patches; ++q) out(p, q) = mean;
  }
  return out;
}

}  // namespace ethead::audio
