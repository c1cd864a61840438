// The saliency profile and its patch aggregation against a numpy reference
// written from the paper's appendix, on a constructed F0 track.
#include "ethead/audio/saliency.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "ethead/core/error.h"

namespace ethead::audio {
namespace {
using ethead::testing::ReadRaw;
using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;
using ethead::testing::WriteRaw;

// 300 frames: unvoiced gaps, a calm stretch near 120 Hz, an excited stretch
// rising to 260 Hz and a low stretch near 90 Hz.
std::vector<float> ConstructedF0() {
  std::vector<float> f0(300, 0.0f);
  for (int t = 10; t < 100; ++t) f0[t] = 120.0f + 5.0f * std::sin(t * 0.2f);
  for (int t = 120; t < 200; ++t) f0[t] = 140.0f + 1.5f * (t - 120);
  for (int t = 230; t < 290; ++t) f0[t] = 90.0f + 3.0f * std::cos(t * 0.3f);
  return f0;
}

// |ours - ref| <= 1e-5 (1 + |ref|): float32 against float64 (the profile is >= 0).
constexpr double kAtol = 1e-5, kRtol = 1e-5;

TEST(Saliency, MatchesAppendixFormula) {
  TempDir dir;
  const auto f0 = ConstructedF0();
  WriteRaw(dir / "f0.f32", f0);
  const int patch = 16, stride = 10, freq_patches = 8;
  ASSERT_TRUE(
      Succeeded(RunPython("audio/saliency_reference.py", dir / "f0.f32 16 10 8 " + dir / "utt_")));
  const auto profile = SaliencyProfile(f0);
  EXPECT_ALLCLOSE(profile, ReadRaw<double>(dir / "utt_profile.f64"), kAtol, kRtol);
  for (size_t t = 0; t < f0.size(); ++t)
    if (f0[t] == 0) EXPECT_EQ(profile[t], 0.0f);

  const FeatureMatrix patches = PatchSaliency(profile, patch, stride, freq_patches);
  EXPECT_EQ(patches.rows, (300 - patch) / stride + 1);
  EXPECT_EQ(patches.cols, freq_patches);
  EXPECT_ALLCLOSE(patches.data, ReadRaw<double>(dir / "utt_patches.f64"), kAtol, kRtol);

  // A speaker's statistics file as the baseline instead of the utterance.
  LogF0StatsAccumulator speaker;
  speaker.Add(f0);
  speaker.Add(std::vector<float>(50, 100.0f));
  const LogF0Stats stats = speaker.Get();
  SaveLogF0Stats(dir / "speaker.json", stats);
  const LogF0Stats loaded = LoadLogF0Stats(dir / "speaker.json");
  EXPECT_DOUBLE_EQ(loaded.mean, stats.mean);
  EXPECT_DOUBLE_EQ(loaded.std, stats.std);
  EXPECT_EQ(loaded.count, 230 + 50);
  char args[256];
  std::snprintf(args, sizeof(args), " 16 10 8 %s %.17g %.17g", (dir / "spk_").c_str(), stats.mean,
                stats.std);
  ASSERT_TRUE(Succeeded(RunPython("audio/saliency_reference.py", dir / "f0.f32" + args)));
  EXPECT_ALLCLOSE(SaliencyProfile(f0, loaded), ReadRaw<double>(dir / "spk_profile.f64"), kAtol,
                  kRtol);
}

TEST(Saliency, DegenerateTracks) {
  EXPECT_EQ(SaliencyProfile(std::vector<float>(10, 0.0f)), std::vector<float>(10, 0.0f));
  // One pitch throughout: no spread, so no deviation anywhere.
  EXPECT_EQ(SaliencyProfile(std::vector<float>(10, 150.0f)), std::vector<float>(10, 0.0f));
  EXPECT_EQ(PatchSaliency(std::vector<float>(5, 1.0f), 16, 16, 4).rows, 0);
  EXPECT_THROW(PatchSaliency(std::vector<float>(5, 1.0f), 0, 16, 4), Error);
}

TEST(Saliency, BadStatisticsFile) {
  TempDir dir;
  std::ofstream(dir / "bad.json") << R"({"log_f0_mean": 5.0, "log_f0_std": 0})";
  std::ofstream(dir / "unknown.json") << R"({"log_f0_mean": 5.0, "log_f0_std": 0.2, "x": 1})";
  for (const char* name : {"bad.json", "unknown.json", "missing.json"}) {
    try {
      LoadLogF0Stats(dir / name);
      ADD_FAILURE() << name << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace ethead::audio
