// F0 on synthetic harmonic signals whose F0 contour is known exactly: steady
// tones, vibrato and glides across 70-500 Hz, clean and in white noise at 20 dB
// SNR. Gross errors (> 20 % off) must stay below 1 % of the voiced frames and
// the median relative error below 1 %.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <thread>

#include "ethead/audio/f0.h"

namespace ethead::audio {
namespace {

constexpr int kRate = 16000;

struct Case {
  const char* name;
  std::function<double(double)> f0;  // Hz at time t (s)
  double seconds;
};

// Harmonics up to 5 kHz with a -6 dB/octave tilt, phase integrated from f0(t).
std::vector<float> Synthesise(const Case& c, double snr_db, uint32_t seed) {
  const int n = static_cast<int>(c.seconds * kRate);
  std::vector<float> x(n);
  double phase = 0.0, power = 0.0;
  std::vector<double> clean(n);
  for (int i = 0; i < n; ++i) {
    const double f = c.f0(double(i) / kRate);
    double v = 0.0;
    for (int k = 1; k * f < 5000.0; ++k) v += std::sin(k * phase + 0.3 * k) / k;
    clean[i] = 0.3 * v;
    power += clean[i] * clean[i];
    phase += 2.0 * M_PI * f / kRate;
  }
  power /= n;
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, std::sqrt(power / std::pow(10.0, snr_db / 10.0)));
  for (int i = 0; i < n; ++i)
    x[i] = static_cast<float>(clean[i] + (snr_db < 100 ? noise(rng) : 0.0));
  return x;
}

std::vector<Case> Cases() {
  return {
      {"steady 100 Hz", [](double) { return 100.0; }, 1.5},
      {"steady 250 Hz", [](double) { return 250.0; }, 1.5},
      {"steady 440 Hz", [](double) { return 440.0; }, 1.5},
      {"vibrato 220 Hz +-6% at 5.5 Hz",
       [](double t) { return 220.0 * (1.0 + 0.06 * std::sin(2 * M_PI * 5.5 * t)); }, 2.0},
      {"vibrato 120 Hz +-8% at 4 Hz",
       [](double t) { return 120.0 * (1.0 + 0.08 * std::sin(2 * M_PI * 4.0 * t)); }, 2.0},
      {"glide up 70 -> 500 Hz", [](double t) { return 70.0 * std::pow(500.0 / 70.0, t / 2.5); },
       2.5},
      {"glide down 500 -> 70 Hz", [](double t) { return 500.0 * std::pow(70.0 / 500.0, t / 2.5); },
       2.5},
      {"linear glide 80 -> 300 Hz", [](double t) { return 80.0 + 220.0 * t / 2.0; }, 2.0},
  };
}

void Check(double snr_db) {
  const F0Config config;
  const F0Tracker tracker(config, kRate);
  uint32_t seed = 1;
  for (const Case& c : Cases()) {
    SCOPED_TRACE(c.name);
    const auto x = Synthesise(c, snr_db, seed++);
    const F0Track track = tracker.Compute(x);
    // Interior frames only: the outermost windows reach past the signal.
    const int64_t frames = static_cast<int64_t>(track.f0.size());
    const int64_t edge = 4;
    int64_t evaluated = 0, unvoiced = 0, gross = 0;
    std::vector<double> rel;
    for (int64_t t = edge; t < frames - edge; ++t) {
      const double truth = c.f0(double(t * config.hop_length) / kRate);
      ++evaluated;
      if (track.f0[t] <= 0) {
        ++unvoiced;
        continue;
      }
      const double e = std::abs(track.f0[t] - truth) / truth;
      rel.push_back(e);
      if (e > 0.2) ++gross;
    }
    ASSERT_FALSE(rel.empty());
    std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
    const double median = rel[rel.size() / 2];
    const double gpe = double(gross) / rel.size();
    double mean_voicing = 0.0;
    for (int64_t t = edge; t < frames - edge; ++t) mean_voicing += track.voicing[t];
    mean_voicing /= evaluated;
    std::printf(
        "%-32s snr %-5s GPE %.2f%%  median err %.3f%%  unvoiced %lld/%lld  P(voiced) %.3f\n",
        c.name, snr_db > 100 ? "clean" : "20 dB", 100 * gpe, 100 * median,
        static_cast<long long>(unvoiced), static_cast<long long>(evaluated), mean_voicing);
    EXPECT_LT(gpe, 0.01);
    EXPECT_LT(median, 0.01);
    // Every frame of these signals is voiced.
    EXPECT_LE(unvoiced, evaluated / 100);
    EXPECT_GT(mean_voicing, 0.95);
  }
}

TEST(F0Synthetic, Clean) { Check(1000.0); }
TEST(F0Synthetic, WhiteNoise20dB) { Check(20.0); }

TEST(F0Synthetic, SilenceAndNoiseAreUnvoiced) {
  const F0Tracker tracker(F0Config{}, kRate);
  // 0.5 s tone, then 0.5 s of silence, then 0.5 s of white noise.
  std::vector<float> x(24000, 0.0f);
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.1f);
  for (int i = 0; i < 8000; ++i) x[i] = 0.3f * std::sin(2 * M_PI * 150.0 * i / kRate);
  for (int i = 16000; i < 24000; ++i) x[i] = noise(rng);
  const F0Track track = tracker.Compute(x);
  int voiced_silence = 0, voiced_noise = 0;
  for (int t = 60; t < 95; ++t) voiced_silence += track.f0[t] > 0;
  for (int t = 105; t < 145; ++t) voiced_noise += track.f0[t] > 0;
  EXPECT_EQ(voiced_silence, 0);
  EXPECT_LE(voiced_noise, 2);
  for (int t = 60; t < 95; ++t) EXPECT_LT(track.voicing[t], 0.05);
  EXPECT_EQ(track.f0.size(), 1u + x.size() / 160);
}

TEST(F0Synthetic, ConcurrentCallsAgree) {
  const F0Tracker tracker(F0Config{}, kRate);
  const auto x = Synthesise(Cases()[3], 20.0, 11);
  const F0Track single = tracker.Compute(x);
  std::vector<F0Track> results(4);
  std::vector<std::thread> threads;
  for (int i = 0; i < 4; ++i)
    threads.emplace_back([&, i] {
      const F0Tracker local(F0Config{}, kRate);  // planning from several threads
      results[i] = i % 2 ? local.Compute(x) : tracker.Compute(x);
    });
  for (auto& t : threads) t.join();
  for (const auto& r : results) {
    EXPECT_EQ(r.f0, single.f0);
    EXPECT_EQ(r.voicing, single.voicing);
  }
}

}  // namespace
}  // namespace ethead::audio
