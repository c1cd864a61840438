// Lip articulation from a phoneme timeline, for the synthetic corpus: every
// espeak-ng phoneme (its English mnemonics: p, b, m, a, A:, aI, oU, _, ...)
// belongs to a viseme class with an articulation target (jaw opening and four
// lip coefficients), diphthongs to two targets in sequence, and the tracks
// are a dominance-weighted blend of the targets (Cohen & Massaro 1993): each
// segment dominates with weight `dominance` inside itself and exp(-d / tau)
// at distance d outside, so neighbours leak into one another (coarticulation)
// and closures (/p b m/) and rounding (/w/, /u:/) reach their targets even in
// short segments. The frame at index n is evaluated at time n / fps.
#ifndef ETHEAD_SYNTH_VISEMES_H_
#define ETHEAD_SYNTH_VISEMES_H_

#include <cstdint>
#include <string>
#include <vector>

namespace ethead::synth {

// One phoneme of a clip, times in seconds from the clip's start.
struct PhonemeSegment {
  std::string phoneme;  // espeak-ng mnemonic; "_" and "_:" are pauses
  double start = 0.0, end = 0.0;
};

enum class VisemeClass {
  kSilence,       // _ _: (and anything unknown at a pause)
  kBilabial,      // p b m: lips closed
  kLabiodental,   // f v: lower lip to the upper teeth
  kDental,        // T D
  kAlveolar,      // t d n l s z (and the flap t#)
  kPostalveolar,  // S Z tS dZ: lips protruded
  kVelar,         // k g N x
  kApproximantR,  // r
  kApproximantW,  // w: rounded, nearly closed
  kApproximantJ,  // j
  kGlottal,       // h: takes the shape of its neighbours
  kOpenVowel,     // a a# A: A@ aa 0 aI aU (first part)
  kRoundOpen,     // O: O@ o@ OI (first part)
  kMidVowel,      // E e@ eI 3 3: V @ @L ...
  kCloseFront,    // i i: I I2 i@ (and the second part of aI eI OI)
  kRounded,       // u: U U@ oU (and the second part of aU oU)
};

// "silence", "bilabial", ...
const char* VisemeClassName(VisemeClass c);

// What the mouth aims at, in the units of the sequence files: jaw opening is
// the jaw's x rotation in radians (positive opens), the others are FLAME
// expression coefficients of the synthetic model (docs/synthetic-corpus.md):
// open = exp[0] (lips part), spread = exp[1] (mouth corners out and up),
// pucker = exp[3] (lips forward and together), press = exp[5] (lips pressed).
struct ArticulationTarget {
  double jaw = 0.0, open = 0.0, spread = 0.0, pucker = 0.0, press = 0.0;
};

struct Viseme {
  VisemeClass cls = VisemeClass::kSilence;
  double dominance = 1.0;                   // weight inside the segment
  std::vector<ArticulationTarget> targets;  // one, or two for diphthongs (halves)
};

// Class of an espeak-ng English phoneme mnemonic; unknown mnemonics fall back
// on their first character (a vowel letter or a consonant letter), then on
// kSilence.
VisemeClass ClassifyPhoneme(const std::string& mnemonic);
Viseme PhonemeViseme(const std::string& mnemonic);

// The rest pose between utterances (the kSilence target).
ArticulationTarget RestTarget();

// Tracks of `frames` frames at `fps`: (frames,) targets blended as described
// above. Times outside every segment take the rest target.
std::vector<ArticulationTarget> ArticulateLips(const std::vector<PhonemeSegment>& phonemes,
                                               int64_t frames, double fps);

}  // namespace ethead::synth

#endif  // ETHEAD_SYNTH_VISEMES_H_
