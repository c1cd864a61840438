// The log-Mel spectrogram against torchaudio.transforms.MelSpectrogram (float64)
// for the default config and several others.
#include "ethead/audio/mel.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <thread>

#include "common/test_util.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"

namespace ethead::audio {
namespace {
using ethead::testing::ReadRaw;
using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;
using ethead::testing::WriteRaw;

// 1.3 s of a vibrato harmonic tone, a noise burst, silence and a chirp, with a
// faint noise floor: energy across the band and across a wide dynamic range.
std::vector<float> TestSignal() {
  const int sr = 16000;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<float> x(20800);
  double phase = 0.0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double t = double(i) / sr;
    double v = 0.0;
    if (t < 0.5) {
      const double f0 = 180.0 * (1.0 + 0.05 * std::sin(2 * M_PI * 5.0 * t));
      phase += 2 * M_PI * f0 / sr;
      for (int k = 1; k * 180.0 < 7000; ++k) v += 0.3 / k * std::sin(k * phase);
    } else if (t < 0.7) {
      v = 0.2 * noise(rng);
    } else if (t < 0.85) {
      v = 0.0;
    } else {
      v = 0.4 * std::sin(2 * M_PI * (100.0 * t + 3000.0 * (t - 0.85) * (t - 0.85)));
    }
    x[i] = static_cast<float>(v + 1e-3 * noise(rng));
  }
  return x;
}

std::vector<MelConfig> Configs() {
  std::vector<MelConfig> cs(5);
  // cs[0]: the defaults of the issue.
  cs[1].n_fft = 1024;  // another FFT size and hop, Hamming window
  cs[1].win_length = 800;
  cs[1].hop_length = 256;
  cs[1].window = "hamming";
  cs[1].n_mels = 80;
  cs[2].mel_scale = "slaney";  // slaney scale and norm
  cs[2].norm = "slaney";
  cs[2].n_mels = 64;
  cs[2].f_min = 50.0;
  cs[3].center = false;  // no padding
  cs[3].n_fft = 400;
  cs[3].win_length = 400;
  cs[4].power = 1.0;  // magnitude, other padding, f_max null
  cs[4].pad_mode = "constant";
  cs[4].f_max.reset();
  cs[4].n_mels = 40;
  cs[4].window = "blackman";
  return cs;
}

TEST(MelSpectrogram, MatchesTorchaudio) {
  TempDir dir;
  const auto signal = TestSignal();
  WriteRaw(dir / "signal.f32", signal);
  const auto configs = Configs();
  Json list = Json::array();
  for (const auto& c : configs) list.push_back(ToJson(c));
  std::ofstream(dir / "configs.json") << list.dump();
  ASSERT_TRUE(Succeeded(RunPython("audio/mel_reference.py",
                                  dir / "signal.f32 " + dir / "configs.json " + dir / "ref")));
  for (size_t i = 0; i < configs.size(); ++i) {
    SCOPED_TRACE("config " + ToJson(configs[i]).dump());
    const MelSpectrogram mel(configs[i]);
    const FeatureMatrix ours = mel.Compute(signal);
    const auto ref = ReadRaw<double>(dir / ("ref" + std::to_string(i) + ".f64"));
    ASSERT_EQ(ours.rows, NumFrames(configs[i], signal.size()));
    ASSERT_EQ(static_cast<size_t>(ours.rows * ours.cols), ref.size());
    // Two measures. The relative error of the log-Mel output,
    // |a - b| / max(|b|, 1), is what the issue bounds by 1e-4. |a - b| itself is
    // the relative error of (mel + log_offset): in bands 80-90 dB below the
    // loudest bin of a frame, single-precision FFT rounding dominates it, and
    // torchaudio in float32 shows the same effect (its error is printed beside
    // ours), so that measure gets a looser bound.
    const auto ref32 = ReadRaw<double>(dir / ("ref" + std::to_string(i) + ".f32ref.f64"));
    ASSERT_EQ(ref32.size(), ref.size());
    double rel_log = 0.0, rel_mel = 0.0, rel_mel_torch32 = 0.0;
    for (size_t k = 0; k < ref.size(); ++k) {
      const double e = std::abs(double(ours.data[k]) - ref[k]);
      rel_log = std::max(rel_log, e / std::max(std::abs(ref[k]), 1.0));
      rel_mel = std::max(rel_mel, e);
      rel_mel_torch32 = std::max(rel_mel_torch32, std::abs(ref32[k] - ref[k]));
    }
    std::printf(
        "config %zu: %lld x %lld, log-Mel rel. error %.2g; (mel+offset) rel. error: ours %.2g, "
        "torchaudio float32 %.2g\n",
        i, static_cast<long long>(ours.rows), static_cast<long long>(ours.cols), rel_log, rel_mel,
        rel_mel_torch32);
    EXPECT_LE(rel_log, 1e-4);
    EXPECT_LE(rel_mel, 2e-3);

    const FeatureMatrix fb = mel.FilterBank();
    const auto ref_fb = ReadRaw<double>(dir / ("ref" + std::to_string(i) + ".fb.f64"));
    ASSERT_EQ(static_cast<size_t>(fb.rows * fb.cols), ref_fb.size());
    double fb_scale = 0.0, fb_err = 0.0;
    for (size_t k = 0; k < ref_fb.size(); ++k) {
      fb_scale = std::max(fb_scale, std::abs(ref_fb[k]));
      fb_err = std::max(fb_err, std::abs(fb.data[k] - ref_fb[k]));
    }
    EXPECT_LE(fb_err, 1e-5 * fb_scale);
  }
}

TEST(MelSpectrogram, ConcurrentCallsAgree) {
  const auto signal = TestSignal();
  const MelSpectrogram mel(MelConfig{});
  const FeatureMatrix single = mel.Compute(signal);
  std::vector<FeatureMatrix> results(4);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i)
    threads.emplace_back([&, i] {
      // Each thread also plans its own transform, exercising the planner lock.
      const MelSpectrogram local(Configs()[i % 5]);
      (void)local.Compute(signal);
      results[i] = mel.Compute(signal);
    });
  for (auto& t : threads) t.join();
  for (const auto& r : results) EXPECT_EQ(r.data, single.data);
}

TEST(MelSpectrogram, RejectsBadInput) {
  const MelSpectrogram mel(MelConfig{});
  EXPECT_THROW(mel.Compute(std::vector<float>{}), Error);
  std::vector<float> nan(1000, 0.1f);
  nan[10] = std::nanf("");
  EXPECT_THROW(mel.Compute(nan), Error);
  EXPECT_THROW(mel.Compute(std::vector<float>(100, 0.1f)), Error);  // < n_fft/2 for reflect
  MelConfig bad;
  bad.win_length = 1000;
  try {
    bad.Validate();
    FAIL() << "win_length > n_fft accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("mel.win_length"), std::string::npos) << e.what();
  }
  EXPECT_THROW(FromJson<MelConfig>(Json::parse(R"({"norm": "area"})")), Error);
  EXPECT_THROW(FromJson<MelConfig>(Json::parse(R"({"n_ffts": 512})")), Error);
}

}  // namespace
}  // namespace ethead::audio
