// Decoding of files written by python-soundfile (WAV, FLAC, OGG/Vorbis at
// several rates, channel counts and sample formats) and libsoxr resampling,
// checked against the tones the files were made of and against
// scipy.signal.resample_poly.
#include "ethead/audio/decode.h"

#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <new>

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

struct FileSpec {
  std::string name, format, subtype;
  int rate, channels;
  double seconds;
  std::vector<double> freqs, amps;
  double tolerance;  // on amplitudes and residual RMS (lossy codecs get more)
};

// Least-squares amplitude of sin(2 pi f t) and cos(2 pi f t) in x over
// [skip, n - skip): a delay shows up as a cosine part.
void FitTone(const std::vector<float>& x, int rate, double f, int skip, double* sin_amp,
             double* cos_amp) {
  double ss = 0, cc = 0, sc = 0, xs = 0, xc = 0;
  for (size_t i = skip; i + skip < x.size(); ++i) {
    const double s = std::sin(2 * M_PI * f * i / rate), c = std::cos(2 * M_PI * f * i / rate);
    ss += s * s;
    cc += c * c;
    sc += s * c;
    xs += x[i] * s;
    xc += x[i] * c;
  }
  const double det = ss * cc - sc * sc;
  *sin_amp = (xs * cc - xc * sc) / det;
  *cos_amp = (xc * ss - xs * sc) / det;
}

TEST(Decode, FormatsRatesAndChannels) {
  TempDir dir;
  const std::vector<FileSpec> specs = {
      // 3 s at 44.1 kHz: more than two of the decoder's blocks.
      {"a.wav", "WAV", "PCM_16", 44100, 2, 3.0, {440, 1000}, {0.5, 0.3}, 2e-3},
      {"b.flac", "FLAC", "PCM_24", 22050, 1, 1.0, {300}, {0.7}, 2e-3},
      {"c.ogg", "OGG", "VORBIS", 48000, 2, 1.0, {500, 500}, {0.6, 0.2}, 3e-2},
      {"d.wav", "WAV", "FLOAT", 8000, 3, 1.0, {200, 200, 200}, {0.3, 0.6, 0.9}, 2e-3},
      {"e.wav", "WAV", "PCM_32", 16000, 1, 1.0, {1234}, {0.5}, 1e-4},
      {"f.flac", "FLAC", "PCM_16", 96000, 2, 1.0, {3000, 5000}, {0.4, 0.2}, 2e-3},
  };
  Json list = Json::array();
  for (const auto& s : specs)
    list.push_back({{"path", dir / s.name},
                    {"rate", s.rate},
                    {"channels", s.channels},
                    {"seconds", s.seconds},
                    {"format", s.format},
                    {"subtype", s.subtype},
                    {"freqs", s.freqs},
                    {"amps", s.amps}});
  std::ofstream(dir / "spec.json") << list.dump();
  ASSERT_TRUE(Succeeded(RunPython("audio/write_audio.py", dir / "spec.json")));

  for (const auto& s : specs) {
    SCOPED_TRACE(s.name);
    AudioFileInfo info;
    const auto x = LoadAudio(dir / s.name, 16000, &info);
    EXPECT_EQ(info.sample_rate, s.rate);
    EXPECT_EQ(info.channels, s.channels);
    const int64_t n = std::llround(s.seconds * s.rate);
    EXPECT_EQ(info.frames, n);
    EXPECT_EQ(static_cast<int64_t>(x.size()), std::llround(double(n) * 16000 / s.rate));
    // The average of the channels: each distinct tone with amplitude sum / channels.
    std::vector<double> freqs, amps;
    for (size_t c = 0; c < s.freqs.size(); ++c) {
      auto it = std::find(freqs.begin(), freqs.end(), s.freqs[c]);
      if (it == freqs.end()) {
        freqs.push_back(s.freqs[c]);
        amps.push_back(s.amps[c] / s.channels);
      } else {
        amps[it - freqs.begin()] += s.amps[c] / s.channels;
      }
    }
    const int skip = 1600;  // 0.1 s: keep the resampler's edges out
    std::vector<double> residual(x.begin(), x.end());
    for (size_t k = 0; k < freqs.size(); ++k) {
      double sa, ca;
      FitTone(x, 16000, freqs[k], skip, &sa, &ca);
      std::printf("%s: %g Hz amplitude %.5f (expected %.5f), cosine part %.2g\n", s.name.c_str(),
                  freqs[k], sa, amps[k], ca);
      EXPECT_NEAR(sa, amps[k], s.tolerance);
      EXPECT_NEAR(ca, 0.0, s.tolerance);  // no delay
      for (size_t i = 0; i < x.size(); ++i)
        residual[i] -= amps[k] * std::sin(2 * M_PI * freqs[k] * i / 16000);
    }
    double rms = 0.0;
    for (size_t i = skip; i + skip < x.size(); ++i) rms += residual[i] * residual[i];
    rms = std::sqrt(rms / (x.size() - 2 * skip));
    EXPECT_LT(rms, s.tolerance);
    for (float v : x) ASSERT_TRUE(v >= -1.0f && v <= 1.0f);
  }
}

TEST(Decode, ResampleMatchesScipy) {
  TempDir dir;
  const std::vector<int> rates = {48000, 44100, 22050, 8000};
  std::vector<std::vector<float>> inputs;
  std::string jobs;
  for (int in_rate : rates) {
    // Tones spread over the band where both resamplers are flat: below 0.3 of
    // the lower rate (scipy's filter droops above that).
    const double top = 0.3 * std::min(in_rate, 16000);
    std::vector<float> x(in_rate);  // 1 s
    for (size_t i = 0; i < x.size(); ++i) {
      double v = 0.0;
      for (int k = 1; k <= 8; ++k) v += 0.1 * std::sin(2 * M_PI * top * k / 8 * i / in_rate + k);
      x[i] = static_cast<float>(v);
    }
    const std::string r = std::to_string(in_rate);
    WriteRaw(dir / ("in" + r + ".f32"), x);
    jobs += " " + dir / ("in" + r + ".f32") + ":" + r + ":" + dir / ("ref" + r + ".f64");
    inputs.push_back(std::move(x));
  }
  ASSERT_TRUE(Succeeded(RunPython("audio/resample_reference.py", "16000" + jobs)));
  for (size_t j = 0; j < rates.size(); ++j) {
    SCOPED_TRACE(rates[j]);
    const auto ref = ReadRaw<double>(dir / ("ref" + std::to_string(rates[j]) + ".f64"));
    const auto y = Resample(inputs[j], rates[j], 16000);
    ASSERT_EQ(y.size(), ref.size());
    double err = 0.0, norm = 0.0;
    for (size_t i = 400; i + 400 < y.size(); ++i) {
      err += (y[i] - ref[i]) * (y[i] - ref[i]);
      norm += ref[i] * ref[i];
    }
    const double rel = std::sqrt(err / norm);
    std::printf("%d -> 16000 Hz: relative RMS difference to scipy %.2g\n", rates[j], rel);
    EXPECT_LT(rel, 1e-3);
  }
}

TEST(Decode, ErrorsNameTheFileAndProblem) {
  TempDir dir;
  auto expect_error = [](const std::string& path, const std::string& what) {
    try {
      LoadAudio(path);
      ADD_FAILURE() << path << " decoded without error";
    } catch (const Error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(path), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  expect_error(dir / "missing.wav", "no such file");
  std::ofstream(dir / "text.wav") << "not audio at all\n";
  expect_error(dir / "text.wav", "unsupported or unreadable audio format");
  EXPECT_THROW(Resample({0.1f, 0.2f}, 0, 16000), Error);
  std::vector<float> bad = {0.1f, std::nanf("")};
  EXPECT_THROW(CheckSignal(bad.data(), 2, "x"), Error);
  EXPECT_THROW(CheckSignal(bad.data(), 0, "x"), Error);
}

#if defined(__SANITIZE_ADDRESS__)
#define ETHEAD_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define ETHEAD_TEST_ASAN 1
#endif
#endif

// fuzz_wav (fuzz/corpus/wav/oom-flac-announces-20-hours.flac): a 380-byte FLAC
// header announcing 20 hours of 7 channels at 284 kHz made LoadAudio reserve
// 4 GB for its output before decoding anything. A child process whose
// address space may grow by 1 GB at most decodes it: the reservation then
// fails with std::bad_alloc (exit 2); the bounded one ends in the file's
// ethead::Error (exit 1). ASan's shadow memory needs an unlimited address
// space, so there the fuzzer's replay of the corpus (-malloc_limit_mb) checks it.
TEST(Decode, AnnouncedLengthDoesNotDriveTheAllocation) {
#ifdef ETHEAD_TEST_ASAN
  GTEST_SKIP() << "RLIMIT_AS does not work under AddressSanitizer";
#else
  const std::string path =
      std::string(ETHEAD_SOURCE_DIR) + "/fuzz/corpus/wav/oom-flac-announces-20-hours.flac";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    long pages = 0;
    std::ifstream("/proc/self/statm") >> pages;
    const rlim_t now = static_cast<rlim_t>(pages) * static_cast<rlim_t>(sysconf(_SC_PAGESIZE));
    const rlimit lim = {now + (rlim_t{1} << 30), now + (rlim_t{1} << 30)};
    int code = 5;
    if (setrlimit(RLIMIT_AS, &lim) != 0) _exit(6);
    try {
      LoadAudio(path);
      code = 0;
    } catch (const Error& e) {
      code = std::string(e.what()).find(path) != std::string::npos ? 1 : 3;
    } catch (const std::bad_alloc&) {
      code = 2;
    } catch (...) {
      code = 4;
    }
    _exit(code);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1)
      << "0: decoded, 2: std::bad_alloc, 3: an Error not naming the file, 4: another exception";
#endif
}

// fuzz_wav (fuzz/corpus/wav/crash-51-frames-at-537-mhz.wav): 51 frames at
// 536871912 Hz resample to no sample at 16 kHz; LoadAudio returned the empty
// signal its contract says it refuses.
// The fuzz finding (51 frames at 537 MHz resampled to no sample) is now
// refused at the header: its rate is outside the range any recording has.
TEST(Decode, FuzzedHugeSampleRateIsAnError) {
  const std::string path =
      std::string(ETHEAD_SOURCE_DIR) + "/fuzz/corpus/wav/crash-51-frames-at-537-mhz.wav";
  std::string msg;
  try {
    LoadAudio(path);
  } catch (const Error& e) {
    msg = e.what();
  }
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("sample rate 536871912 Hz is outside [1000, 768000] Hz"), std::string::npos)
      << msg;
}

}  // namespace
}  // namespace ethead::audio
