// Visemes and coarticulation against the dominance formula of
// docs/synthetic-corpus.md, espeak-ng synthesis (timeline, determinism) and
// pitch-accent detection on contours with known peaks.
#include "ethead/synth/visemes.h"

#include <gtest/gtest.h>

#include <cmath>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/synth/speech_synth.h"
#include "ethead/synth/synthetic_corpus.h"

namespace ethead::synth {
namespace {

TEST(Visemes, ClassesOfEspeakMnemonics) {
  EXPECT_EQ(ClassifyPhoneme("m"), VisemeClass::kBilabial);
  EXPECT_EQ(ClassifyPhoneme("b"), VisemeClass::kBilabial);
  EXPECT_EQ(ClassifyPhoneme("A:"), VisemeClass::kOpenVowel);
  EXPECT_EQ(ClassifyPhoneme("aI"), VisemeClass::kOpenVowel);
  EXPECT_EQ(PhonemeViseme("aI").targets.size(), 2u);
  EXPECT_EQ(ClassifyPhoneme("u:"), VisemeClass::kRounded);
  EXPECT_EQ(ClassifyPhoneme("_:"), VisemeClass::kSilence);
  EXPECT_EQ(ClassifyPhoneme("a2"), VisemeClass::kOpenVowel);  // unknown: by its first letter
  EXPECT_EQ(ClassifyPhoneme("#!"), VisemeClass::kSilence);
  EXPECT_STREQ(VisemeClassName(VisemeClass::kBilabial), "bilabial");
}

// The blend at time t written out from the formula: sum_i D_i(t) T_i / sum_i D_i(t),
// D_i(t) = alpha_i exp(-max(0, |t - centre_i| - half_i) / tau).
double Blend(const std::vector<std::tuple<double, double, double, double>>& segs, double t,
             double tau) {  // (start, end, alpha, target)
  double num = 0, den = 0;
  for (const auto& [a, b, alpha, target] : segs) {
    const double d = std::max({0.0, a - t, t - b});
    const double w = alpha * std::exp(-d / tau);
    num += w * target;
    den += w;
  }
  return num / den;
}

TEST(Visemes, BlendIsTheDominanceFormula) {
  // _ [0, 0.4), m [0.4, 0.46), A: [0.46, 0.70), _ [0.70, 1.2)
  const std::vector<PhonemeSegment> ph = {
      {"_", 0.0, 0.4}, {"m", 0.4, 0.46}, {"A:", 0.46, 0.70}, {"_", 0.70, 1.2}};
  const auto tracks = ArticulateLips(ph, 30, 25.0);
  const double rest = RestTarget().jaw;
  const auto m = PhonemeViseme("m"), a = PhonemeViseme("A:");
  // The rest segments that pad the utterance (dominance 0.5) are included.
  const std::vector<std::tuple<double, double, double, double>> segs = {
      {-10.0, 0.0, 0.5, rest},
      {0.0, 0.4, 0.5, rest},
      {0.4, 0.46, m.dominance, m.targets[0].jaw},
      {0.46, 0.70, a.dominance, a.targets[0].jaw},
      {0.70, 1.2, 0.5, rest},
      {1.2, 11.2, 0.5, rest}};
  std::vector<double> jaw, want;
  for (int n = 0; n < 30; ++n) {
    jaw.push_back(tracks[n].jaw);
    want.push_back(Blend(segs, n / 25.0, 0.040));
  }
  EXPECT_ALLCLOSE(jaw, want, 1e-6, 1e-15);  // float64 both: rtol about one rounding unit
  // Inside the closure the lips are nearly closed, inside the vowel open.
  EXPECT_LT(tracks[11].jaw, 0.05);  // t = 0.44
  EXPECT_GT(tracks[15].jaw, 0.2);   // t = 0.60
}

TEST(Visemes, DiphthongsMoveBetweenTwoTargets) {
  const std::vector<PhonemeSegment> ph = {{"aI", 0.0, 1.0}};
  const auto tracks = ArticulateLips(ph, 26, 25.0);
  // First half open, second half spread (close front).
  EXPECT_GT(tracks[6].jaw, tracks[19].jaw + 0.1);
  EXPECT_LT(tracks[6].spread, tracks[19].spread - 0.4);
}

TEST(SpeechSynth, TimelineCoversTheSignalAndRepeats) {
  VoiceSettings v;
  const SynthesizedSpeech a = SynthesizeSpeech("Bob met my mom.", v, 16000, 0.2, 0.1);
  const SynthesizedSpeech b = SynthesizeSpeech("Bob met my mom.", v, 16000, 0.2, 0.1);
  EXPECT_EQ(a.audio, b.audio);
  ASSERT_GT(a.audio.size(), 16000u / 2);
  const double total = a.audio.size() / 16000.0;
  EXPECT_EQ(a.phonemes.front().phoneme, "_");
  EXPECT_NEAR(a.phonemes.front().start, 0.0, 1e-9);
  EXPECT_NEAR(a.phonemes.back().end, total, 1e-9);
  int bilabials = 0;
  for (size_t k = 0; k < a.phonemes.size(); ++k) {
    if (k > 0) EXPECT_NEAR(a.phonemes[k].start, a.phonemes[k - 1].end, 1e-9);
    bilabials += ClassifyPhoneme(a.phonemes[k].phoneme) == VisemeClass::kBilabial;
  }
  EXPECT_EQ(bilabials, 6);  // B-o-b, m-et, m-y, m-o-m
  // The lead is silent; the first phoneme after it starts after 0.2 s.
  for (int i = 0; i < 3200; ++i) ASSERT_EQ(a.audio[i], 0.0f) << i;
  EXPECT_GE(a.phonemes[1].start, 0.2 - 1e-9);
  // Faster speech is shorter.
  v.rate_wpm = 260;
  EXPECT_LT(SynthesizeSpeech("Bob met my mom.", v).audio.size(), a.audio.size());
}

TEST(SpeechSynth, UnknownVoiceIsAnError) {
  VoiceSettings v;
  v.voice = "xx-nonexistent";
  EXPECT_THROW(SynthesizeSpeech("hello", v), Error);
}

TEST(PitchAccents, FoundAtTheContourPeaks) {
  // 3 s at 100 Hz: log F0 = log 120 + 0.2 exp(-(t - c)^2 / (2 0.05^2)) at 0.6, 1.5, 2.4 s,
  // unvoiced for the first and last 0.2 s.
  std::vector<float> f0(300, 0.0f);
  for (int k = 20; k < 280; ++k) {
    const double t = k / 100.0;
    double lf = std::log(120.0);
    for (double c : {0.6, 1.5, 2.4}) lf += 0.2 * std::exp(-0.5 * std::pow((t - c) / 0.05, 2));
    f0[k] = static_cast<float>(std::exp(lf));
  }
  const auto accents = FindPitchAccents(f0, 0.1);
  ASSERT_EQ(accents.size(), 3u);
  const double expect[3] = {0.6, 1.5, 2.4};
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(accents[j].first, expect[j], 0.015);
    EXPECT_GT(accents[j].second, 1.0);  // about 0.2 / 0.1 minus smoothing
  }
  // A flat contour has no accents.
  std::vector<float> flat(300, 150.0f);
  EXPECT_TRUE(FindPitchAccents(flat, 0.1).empty());
}

TEST(EmotionStyle, StrongScalesTheDeviationFromNeutral) {
  const EmotionStyle n = GetEmotionStyle(1, 1), a1 = GetEmotionStyle(5, 1),
                     a2 = GetEmotionStyle(5, 2);
  EXPECT_NEAR(a2.frown - n.frown, kStrongGain * (a1.frown - n.frown), 1e-12);
  EXPECT_NEAR(a2.rate_factor - 1, kStrongGain * (a1.rate_factor - 1), 1e-12);
  EXPECT_NEAR(a2.head_gain, std::pow(a1.head_gain, kStrongGain), 1e-12);
  EXPECT_THROW(GetEmotionStyle(1, 2), Error);  // no strong neutral, as in RAVDESS
  EXPECT_THROW(GetEmotionStyle(9, 1), Error);
}

}  // namespace
}  // namespace ethead::synth
