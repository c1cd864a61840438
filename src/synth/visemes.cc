#include "ethead/synth/visemes.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "ethead/core/error.h"

namespace ethead::synth {
namespace {

using T = ArticulationTarget;

// Targets per class: {jaw (rad), open, spread, pucker, press}.
const T kRest = {0.02, 0.0, 0.0, 0.0, 0.0};
const T kBilabialStop = {0.012, -0.3, 0.0, 0.0, 1.0};
const T kBilabialNasal = {0.015, -0.25, 0.0, 0.0, 0.6};
const T kLabiodental = {0.04, 0.1, 0.0, -0.2, 0.5};
const T kDental = {0.07, 0.5, 0.1, 0.0, 0.0};
const T kAlveolar = {0.06, 0.4, 0.25, 0.0, 0.0};
const T kSibilant = {0.05, 0.35, 0.45, 0.0, 0.0};
const T kPostalveolar = {0.06, 0.45, 0.0, 0.7, 0.0};
const T kVelar = {0.09, 0.45, 0.1, 0.0, 0.0};
const T kR = {0.08, 0.35, 0.0, 0.5, 0.0};
const T kW = {0.05, 0.2, 0.0, 1.2, 0.0};
const T kJ = {0.06, 0.3, 0.6, 0.0, 0.0};
const T kH = {0.12, 0.5, 0.0, 0.0, 0.0};
const T kOpen = {0.28, 1.3, 0.1, 0.0, 0.0};
const T kRoundOpen = {0.22, 1.0, 0.0, 0.6, 0.0};
const T kMid = {0.16, 0.8, 0.2, 0.0, 0.0};
const T kMidFront = {0.15, 0.75, 0.35, 0.0, 0.0};
const T kSchwa = {0.11, 0.6, 0.1, 0.0, 0.0};
const T kCloseFront = {0.07, 0.45, 0.8, 0.0, 0.0};
const T kRounded = {0.10, 0.5, 0.0, 1.0, 0.0};
const T kRoundedMid = {0.14, 0.6, 0.0, 0.8, 0.0};

// Time constants (s) of the dominance decay outside a segment, per channel:
// rounding is anticipated earlier than the jaw moves (a known coarticulation
// effect), lip pressing is the most local.
constexpr std::array<double, 5> kTau = {0.040, 0.035, 0.050, 0.080, 0.030};

std::array<double, 5> AsArray(const T& t) { return {t.jaw, t.open, t.spread, t.pucker, t.press}; }

struct Entry {
  const char* mnemonic;
  VisemeClass cls;
  double dominance;
  std::vector<T> targets;
};

// espeak-ng's English phoneme inventory (phsource/ph_english and the
// mnemonics its phoneme events report).
const std::vector<Entry>& Table() {
  using V = VisemeClass;
  static const std::vector<Entry> table = {
      {"_", V::kSilence, 0.5, {kRest}},
      {"_:", V::kSilence, 0.5, {kRest}},
      {"_!", V::kSilence, 0.5, {kRest}},
      {"p", V::kBilabial, 6.0, {kBilabialStop}},
      {"b", V::kBilabial, 6.0, {kBilabialStop}},
      {"m", V::kBilabial, 6.0, {kBilabialNasal}},
      {"f", V::kLabiodental, 4.0, {kLabiodental}},
      {"v", V::kLabiodental, 4.0, {kLabiodental}},
      {"T", V::kDental, 2.0, {kDental}},
      {"D", V::kDental, 2.0, {kDental}},
      {"t", V::kAlveolar, 1.5, {kAlveolar}},
      {"d", V::kAlveolar, 1.5, {kAlveolar}},
      {"t#", V::kAlveolar, 1.0, {kAlveolar}},
      {"n", V::kAlveolar, 1.2, {kAlveolar}},
      {"n-", V::kAlveolar, 1.2, {kAlveolar}},
      {"l", V::kAlveolar, 1.2, {kAlveolar}},
      {"l/2", V::kAlveolar, 1.2, {kAlveolar}},
      {"s", V::kAlveolar, 2.5, {kSibilant}},
      {"z", V::kAlveolar, 2.5, {kSibilant}},
      {"S", V::kPostalveolar, 3.0, {kPostalveolar}},
      {"Z", V::kPostalveolar, 3.0, {kPostalveolar}},
      {"tS", V::kPostalveolar, 3.0, {kPostalveolar}},
      {"dZ", V::kPostalveolar, 3.0, {kPostalveolar}},
      {"k", V::kVelar, 1.0, {kVelar}},
      {"g", V::kVelar, 1.0, {kVelar}},
      {"N", V::kVelar, 1.0, {kVelar}},
      {"x", V::kVelar, 1.0, {kVelar}},
      {"r", V::kApproximantR, 1.5, {kR}},
      {"r-", V::kApproximantR, 1.5, {kR}},
      {"w", V::kApproximantW, 4.0, {kW}},
      {"j", V::kApproximantJ, 1.5, {kJ}},
      {"h", V::kGlottal, 0.3, {kH}},
      {"?", V::kGlottal, 0.3, {kH}},
      {"a", V::kOpenVowel, 1.0, {kOpen}},
      {"a#", V::kMidVowel, 0.7, {kMid}},  // the reduced vowel of "a", "about"
      {"aa", V::kOpenVowel, 1.0, {kOpen}},
      {"A:", V::kOpenVowel, 1.0, {kOpen}},
      {"A@", V::kOpenVowel, 1.0, {kOpen}},
      {"0", V::kOpenVowel, 1.0, {kOpen}},
      {"02", V::kOpenVowel, 1.0, {kOpen}},
      {"aI", V::kOpenVowel, 1.0, {kOpen, kCloseFront}},
      {"aI@", V::kOpenVowel, 1.0, {kOpen, kCloseFront}},
      {"aI3", V::kOpenVowel, 1.0, {kOpen, kCloseFront}},
      {"aU", V::kOpenVowel, 1.0, {kOpen, kRounded}},
      {"aU@", V::kOpenVowel, 1.0, {kOpen, kRounded}},
      {"O:", V::kRoundOpen, 1.0, {kRoundOpen}},
      {"O@", V::kRoundOpen, 1.0, {kRoundOpen}},
      {"o@", V::kRoundOpen, 1.0, {kRoundOpen}},
      {"OI", V::kRoundOpen, 1.0, {kRoundOpen, kCloseFront}},
      {"E", V::kMidVowel, 0.9, {kMidFront}},
      {"e@", V::kMidVowel, 0.9, {kMidFront, kSchwa}},
      {"eI", V::kMidVowel, 0.9, {kMidFront, kCloseFront}},
      {"3", V::kMidVowel, 0.8, {kMid}},
      {"3:", V::kMidVowel, 0.8, {kMid}},
      {"V", V::kMidVowel, 0.9, {kMid}},
      {"@", V::kMidVowel, 0.5, {kSchwa}},
      {"@2", V::kMidVowel, 0.5, {kSchwa}},
      {"@5", V::kMidVowel, 0.5, {kSchwa}},
      {"@L", V::kMidVowel, 0.5, {kSchwa}},
      {"I", V::kCloseFront, 0.9, {kCloseFront}},
      {"I2", V::kCloseFront, 0.8, {kCloseFront}},
      {"I#", V::kCloseFront, 0.8, {kCloseFront}},
      {"i", V::kCloseFront, 0.9, {kCloseFront}},
      {"i:", V::kCloseFront, 1.0, {kCloseFront}},
      {"i@", V::kCloseFront, 0.9, {kCloseFront, kSchwa}},
      {"i@3", V::kCloseFront, 0.9, {kCloseFront, kSchwa}},
      {"u:", V::kRounded, 1.2, {kRounded}},
      {"U", V::kRounded, 1.0, {kRounded}},
      {"U@", V::kRounded, 1.0, {kRounded, kSchwa}},
      {"u@", V::kRounded, 1.0, {kRounded, kSchwa}},
      {"oU", V::kRounded, 1.0, {kRoundedMid, kRounded}},
  };
  return table;
}

const Entry* Find(const std::string& m) {
  for (const Entry& e : Table())
    if (m == e.mnemonic) return &e;
  return nullptr;
}

// Fallback on the first character: vowel letters of espeak's notation, then
// consonants.
const Entry* FallBack(const std::string& m) {
  if (m.empty()) return nullptr;
  std::string head(1, m[0]);
  if (m.size() >= 2 && (m.substr(0, 2) == "tS" || m.substr(0, 2) == "dZ")) head = m.substr(0, 2);
  if (const Entry* e = Find(head)) return e;
  switch (m[0]) {
    case 'A':
    case 'a':
      return Find("a");
    case 'o':
    case 'O':
      return Find("O:");
    case 'e':
      return Find("E");
    case 'u':
      return Find("u:");
    default:
      return nullptr;
  }
}

}  // namespace

const char* VisemeClassName(VisemeClass c) {
  switch (c) {
    case VisemeClass::kSilence:
      return "silence";
    case VisemeClass::kBilabial:
      return "bilabial";
    case VisemeClass::kLabiodental:
      return "labiodental";
    case VisemeClass::kDental:
      return "dental";
    case VisemeClass::kAlveolar:
      return "alveolar";
    case VisemeClass::kPostalveolar:
      return "postalveolar";
    case VisemeClass::kVelar:
      return "velar";
    case VisemeClass::kApproximantR:
      return "approximant_r";
    case VisemeClass::kApproximantW:
      return "approximant_w";
    case VisemeClass::kApproximantJ:
      return "approximant_j";
    case VisemeClass::kGlottal:
      return "glottal";
    case VisemeClass::kOpenVowel:
      return "open_vowel";
    case VisemeClass::kRoundOpen:
      return "round_open_vowel";
    case VisemeClass::kMidVowel:
      return "mid_vowel";
    case VisemeClass::kCloseFront:
      return "close_front_vowel";
    case VisemeClass::kRounded:
      return "rounded_vowel";
  }
  return "?";
}

Viseme PhonemeViseme(const std::string& mnemonic) {
  const Entry* e = Find(mnemonic);
  if (!e) e = FallBack(mnemonic);
  if (!e) e = Find("_");
  return Viseme{e->cls, e->dominance, e->targets};
}

VisemeClass ClassifyPhoneme(const std::string& mnemonic) { return PhonemeViseme(mnemonic).cls; }

ArticulationTarget RestTarget() { return kRest; }

std::vector<ArticulationTarget> ArticulateLips(const std::vector<PhonemeSegment>& phonemes,
                                               int64_t frames, double fps) {
  ETHEAD_CHECK(frames >= 0 && fps > 0, "ArticulateLips: frames ", frames, " and fps ", fps,
               " must be >= 0 and > 0");
  // Sub-segments: diphthongs split into halves with one target each.
  struct Sub {
    double start, end, dominance;
    std::array<double, 5> target;
  };
  std::vector<Sub> subs;
  for (const PhonemeSegment& p : phonemes) {
    ETHEAD_CHECK(p.end >= p.start, "ArticulateLips: phoneme '", p.phoneme, "' ends (", p.end,
                 " s) before it starts (", p.start, " s)");
    const Viseme v = PhonemeViseme(p.phoneme);
    const double n = static_cast<double>(v.targets.size());
    for (size_t k = 0; k < v.targets.size(); ++k) {
      const double a = p.start + (p.end - p.start) * k / n;
      const double b = p.start + (p.end - p.start) * (k + 1) / n;
      subs.push_back({a, b, v.dominance, AsArray(v.targets[k])});
    }
  }
  // A rest segment before and after the utterance so that the mouth settles.
  const double first = subs.empty() ? 0.0 : subs.front().start;
  const double last = subs.empty() ? 0.0 : subs.back().end;
  subs.insert(subs.begin(), {first - 10.0, first, 0.5, AsArray(kRest)});
  subs.push_back({last, last + 10.0, 0.5, AsArray(kRest)});

  std::vector<ArticulationTarget> out(frames);
  for (int64_t n = 0; n < frames; ++n) {
    const double t = n / fps;
    std::array<double, 5> num = {0, 0, 0, 0, 0}, den = {0, 0, 0, 0, 0};
    for (const Sub& s : subs) {
      const double d = std::max({0.0, s.start - t, t - s.end});
      if (d > 0.6) continue;  // exp(-0.6 / 0.03) is far below every other weight that counts
      for (int c = 0; c < 5; ++c) {
        const double w = s.dominance * std::exp(-d / kTau[c]);
        num[c] += w * s.target[c];
        den[c] += w;
      }
    }
    std::array<double, 5> y = AsArray(kRest);
    for (int c = 0; c < 5; ++c)
      if (den[c] > 1e-12) y[c] = num[c] / den[c];
    out[n] = {y[0], y[1], y[2], y[3], y[4]};
  }
  return out;
}

}  // namespace ethead::synth
