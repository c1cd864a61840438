// F0 on synthetic speech from espeak-ng (several voices and pitches) against
// Praat's "To Pitch" with the same floor, ceiling and time step: gross pitch
// error below 5 % on frames both call voiced, voicing decisions agreeing on at
// least 90 % of the frames.
#include <gtest/gtest.h>
#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "common/test_util.h"
#include "ethead/audio/decode.h"
#include "ethead/audio/f0.h"

namespace ethead::audio {
namespace {
using ethead::testing::HaveProgram;
using ethead::testing::RunCommand;
using ethead::testing::TempDir;

void WriteWav(const std::string& path, const std::vector<float>& x, int rate) {
  SF_INFO info{};
  info.samplerate = rate;
  info.channels = 1;
  info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  ASSERT_NE(f, nullptr) << sf_strerror(nullptr);
  sf_writef_float(f, x.data(), static_cast<sf_count_t>(x.size()));
  sf_close(f);
}

struct Voice {
  const char* voice;
  int pitch;  // espeak-ng -p, 0..99
  const char* text;
};

TEST(F0Praat, AgreesOnEspeakSpeech) {
  if (!HaveProgram("espeak-ng") || !HaveProgram("praat"))
    GTEST_SKIP() << "espeak-ng or praat missing (Debian packages espeak-ng, praat)";
  const std::vector<Voice> voices = {
      {"en+m3", 30, "The quick brown fox jumps over the lazy dog, and then it runs away."},
      {"en+f3", 60, "How are you today? I am feeling wonderful, thank you very much."},
      {"en-us+m1", 50, "Please remember to bring the documents to the meeting tomorrow."},
      {"en+f2", 80, "Oh really? That is the most amazing thing I have ever heard!"},
      {"en-us+m5", 15, "Seven slow ships sailed across the silent northern sea."},
  };
  const F0Config config;  // 60-600 Hz, 10 ms
  const int rate = 16000;
  const F0Tracker tracker(config, rate);
  TempDir dir;
  int64_t all_frames = 0, all_agree = 0, all_both = 0, all_gross = 0;
  for (size_t v = 0; v < voices.size(); ++v) {
    SCOPED_TRACE(voices[v].voice);
    const std::string raw = dir / ("v" + std::to_string(v) + ".wav");
    const std::string wav = dir / ("v" + std::to_string(v) + "_16k.wav");
    const std::string out = dir / ("v" + std::to_string(v) + ".txt");
    auto r =
        RunCommand("espeak-ng -v " + std::string(voices[v].voice) + " -p " +
                   std::to_string(voices[v].pitch) + " -w " + raw + " \"" + voices[v].text + "\"");
    ASSERT_EQ(r.exit_code, 0) << r.output;
    // Both trackers see the same 16 kHz signal.
    const std::vector<float> x = LoadAudio(raw, rate);
    WriteWav(wav, x, rate);
    r = RunCommand("praat --run " + std::string(ETHEAD_SOURCE_DIR) +
                   "/tests/audio/praat_pitch.praat " + wav + " " + out + " 0.01 " +
                   std::to_string(config.min_hz) + " " + std::to_string(config.max_hz));
    ASSERT_EQ(r.exit_code, 0) << r.output;
    const F0Track ours = tracker.Compute(x);
    // The voicing probability and the Viterbi decision should tell the same story.
    int64_t consistent = 0;
    for (size_t k = 0; k < ours.f0.size(); ++k)
      consistent += (ours.voicing[k] > 0.5f) == (ours.f0[k] > 0);
    const double consistency = double(consistent) / ours.f0.size();
    EXPECT_GE(consistency, 0.95);

    std::ifstream in(out);
    std::string header;
    std::getline(in, header);
    double t, f;
    int64_t frames = 0, agree = 0, both = 0, gross = 0;
    std::vector<double> rel;
    while (in >> t >> f) {
      // Our frame k is centred at k * hop / rate; Praat's at t.
      const int64_t k = std::llround(t * rate / config.hop_length);
      if (k < 0 || k >= static_cast<int64_t>(ours.f0.size())) continue;
      const bool pv = f > 0, ov = ours.f0[k] > 0;
      ++frames;
      agree += pv == ov;
      if (pv && ov) {
        ++both;
        gross += std::abs(ours.f0[k] - f) > 0.2 * f;
        rel.push_back(std::abs(ours.f0[k] - f) / f);
      }
    }
    ASSERT_GT(both, 50);
    std::nth_element(rel.begin(), rel.begin() + rel.size() / 2, rel.end());
    std::printf(
        "%-10s -p %-3d frames %4lld  voicing agreement %.1f%%  GPE %.2f%%  median diff %.2f%% "
        "(%lld both voiced), P(voiced)>0.5 matches F0>0 on %.1f%%\n",
        voices[v].voice, voices[v].pitch, static_cast<long long>(frames), 100.0 * agree / frames,
        100.0 * gross / both, 100.0 * rel[rel.size() / 2], static_cast<long long>(both),
        100.0 * consistency);
    EXPECT_GE(double(agree) / frames, 0.90);
    EXPECT_LT(double(gross) / both, 0.05);
    all_frames += frames;
    all_agree += agree;
    all_both += both;
    all_gross += gross;
  }
  std::printf("all voices: voicing agreement %.1f%%, GPE %.2f%%\n", 100.0 * all_agree / all_frames,
              100.0 * all_gross / all_both);
}

}  // namespace
}  // namespace ethead::audio
