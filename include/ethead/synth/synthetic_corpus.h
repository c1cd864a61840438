// The synthetic corpus: speech and FLAME motion with a known, learnable
// relation, for testing every training path and the demo where RAVDESS, MEAD,
// HDTF and CelebV-HQ cannot be downloaded. Speech comes from espeak-ng (K
// synthetic speakers, RAVDESS's eight emotions expressed through prosody),
// motion at 25 fps is a deterministic function of what was said and how:
//   lips and jaw   <- the phoneme timeline (visemes, coarticulation), scaled
//                     by the emotion's articulation gain;
//   brows, squint  <- the emotion (offsets) and the F0 saliency profile;
//   head rotation  <- pitch accents (nods and turns, per-speaker style
//                     amplitude), emotion posture, slow drift;
//   shape          <- the speaker.
// docs/synthetic-corpus.md states every rule and range. Clips are named in
// RAVDESS's scheme (03-01-EE-II-SS-RR-AA) so the RAVDESS protocol runs on them.
//
// Layout of a corpus folder:
//   manifest.json                    config, speakers, emotions, sentences, clips
//   Actor_AA/<name>.wav              16 kHz mono PCM-16
//   Actor_AA/<name>.npz              exp [T,50], jaw [T,3], neck [T,3], shape [100], fps
//   annotations/<name>.tsv           phoneme, start_s, end_s, viseme class
//   flame/model.npz, flame/regions.npz   the synthetic FLAME model the motion is for
//   videos/<name>.mp4 + <name>.wav   rendered talking head (only with video on)
#ifndef ETHEAD_SYNTH_SYNTHETIC_CORPUS_H_
#define ETHEAD_SYNTH_SYNTHETIC_CORPUS_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ethead/core/rates.h"
#include "ethead/flame/sequence.h"
#include "ethead/synth/speech_synth.h"
#include "ethead/synth/visemes.h"

namespace ethead::synth {

inline constexpr double kCorpusFps = kMotionFps;
inline constexpr int kCorpusSampleRate = kSpeechRate;
inline constexpr int kMaxSpeakers = 24;  // RAVDESS's actor field

// The built-in sentences (short, rich in bilabials and open vowels; '|' marks
// a phrase break where the emotion's pause goes).
const std::vector<std::string>& CorpusSentences();

struct SyntheticCorpusConfig {
  int64_t speakers = 4;   // actors 01..K, odd male, even female; 1..24
  int64_t sentences = 6;  // size of the sentence pool used, 2..CorpusSentences().size()
  int64_t seed = 0;
  int64_t threads = 2;       // workers for F0 and motion (synthesis itself is serial)
  bool video = false;        // also render videos/ (needs a video writer)
  int64_t video_size = 224;  // pixels of the square video

  template <typename V>
  void Fields(V& v) {
    v("speakers", speakers);
    v("sentences", sentences);
    v("seed", seed);
    v("threads", threads);
    v("video", video);
    v("video_size", video_size);
  }
  void Validate() const;
};

// A speaker's voice and motion style, derived from (actor, seed).
struct SpeakerStyle {
  int actor = 1;
  bool male = true;
  VoiceSettings voice;       // variant, base pitch, range, rate
  double head_style = 1;     // amplitude of accent-driven head motion, 0.5..1.6
  double nod_share = 0.5;    // share of nods (vs turns) in accent motion, 0.3..0.7
  int turn_side = 1;         // +1 or -1: the side of the first turn
  std::vector<float> shape;  // (100,) FLAME shape coefficients
};
SpeakerStyle MakeSpeaker(int actor, uint64_t seed);

// How an emotion shows, at normal intensity (docs/synthetic-corpus.md has the
// table). Strong intensity multiplies every deviation from neutral by
// kStrongGain.
struct EmotionStyle {
  // prosody
  double pitch_shift = 0;    // espeak pitch units
  double range_shift = 0;    // espeak range units
  double rate_factor = 1;    // speaking rate
  double volume_factor = 1;  // amplitude
  double pause_ms = 100;     // at phrase breaks
  // face
  double articulation = 1;   // gain on jaw and lip excursions from rest
  double smile = 0;          // exp[1] offset
  double brow_raise = 0;     // exp[2] offset
  double frown = 0;          // exp[4] offset
  double sneer = 0;          // exp[7] offset (one-sided)
  double squint = 0;         // exp[9] offset
  double brow_saliency = 0;  // exp[2] per unit of smoothed F0 saliency (not scaled by intensity)
  // head
  double head_gain = 1;   // factor on accent nods and turns
  double head_pitch = 0;  // posture, rad (positive: head down)
  double head_yaw = 0;    // posture, rad, towards the speaker's turn side
  double head_roll = 0;   // posture, rad
  double tremor = 0;      // rad, 5 Hz shake
};
inline constexpr double kStrongGain = 1.6;
// emotion 1..8 (RAVDESS codes), intensity 1..2 (neutral: 1 only).
EmotionStyle GetEmotionStyle(int emotion, int intensity);

struct ClipSpec {
  std::string name;  // 03-01-EE-II-SS-RR-AA
  int emotion = 1, intensity = 1, statement = 1, repetition = 1, actor = 1;
  int sentence = 0;  // index into CorpusSentences()
};
// Every clip of the corpus in a fixed order: actors 1..K, then the RAVDESS
// grid of each actor (emotion 1..8, intensity 1..2 (1 for neutral),
// statement 1..2, repetition 1..2): 60 clips per actor. Statement 01 speaks
// the even pool sentences, statement 02 the odd ones, rotating with actor and
// emotion; both repetitions speak the same sentence.
std::vector<ClipSpec> PlanCorpus(const SyntheticCorpusConfig& config);

// One clip, generated in memory.
struct SyntheticClip {
  ClipSpec spec;
  std::string text;                      // as spoken (SSML)
  std::vector<float> audio;              // (N,) 16 kHz, as stored (PCM-16 values / 32767)
  std::vector<PhonemeSegment> phonemes;  // timeline, seconds
  std::vector<double> accents;           // pitch-accent times, seconds
  flame::FlameSequence motion;           // T = round(N / 16000 * 25) frames
};

// The speech part of a clip: voice and prosody of (speaker, emotion,
// intensity, repetition), synthesis, amplitude, quantisation to PCM-16.
struct ClipSpeech {
  std::string text;
  std::vector<float> audio;
  std::vector<PhonemeSegment> phonemes;
};
ClipSpeech SpeakClip(const ClipSpec& spec, const SpeakerStyle& speaker, uint64_t seed);

// The motion part: a deterministic function of the timeline, the emotion, the
// speaker, the F0 track and saliency (100 Hz, hop 10 ms) and the seed.
struct MotionInputs {
  const ClipSpec* spec = nullptr;
  const SpeakerStyle* speaker = nullptr;
  std::vector<PhonemeSegment> phonemes;
  int64_t frames = 0;
  std::vector<float> f0;        // (F,) Hz, 0 unvoiced, frame k at k * 10 ms
  std::vector<float> saliency;  // (F,) |z| of log F0 against the speaker's baseline
  double speaker_log_f0_std = 0.15;
  uint64_t seed = 0;
};
flame::FlameSequence GenerateMotion(const MotionInputs& in, std::vector<double>* accents = nullptr);

// Pitch accents: peaks of the smoothed log F0 at least 0.3 speaker standard
// deviations above the clip's voiced median, 250 ms apart. Returns
// (time in seconds, strength in speaker standard deviations) pairs.
std::vector<std::pair<double, double>> FindPitchAccents(const std::vector<float>& f0,
                                                        double speaker_log_f0_std);

// Documented value ranges, checked for every generated sequence.
struct MotionRanges {
  double jaw_open_min = 0.0, jaw_open_max = 0.4;  // jaw[:, 0], rad
  double jaw_side = 0.03;                         // |jaw[:, 1..2]|, rad
  double exp_abs = 3.0;                           // |exp|
  double neck_abs = 0.4;                          // |neck|, rad per axis
  double shape_abs = 2.5;                         // |shape|
};
MotionRanges CorpusMotionRanges();

// Renders one clip's video: (sequence, path of its wav, path of the .mp4).
using ClipVideoWriter = std::function<void(
    const flame::FlameSequence& motion, const std::string& wav_path, const std::string& mp4_path)>;

struct CorpusSummary {
  int64_t clips = 0;
  double audio_seconds = 0;
  double elapsed_seconds = 0;
};

// Generates every clip of PlanCorpus(config) in memory (synthesis serial, F0
// and motion on config.threads workers; the result does not depend on the
// thread count) and writes the corpus folder `output` atomically: built
// beside it and moved into place. An existing `output` is replaced only if it
// is empty or an earlier corpus (has manifest.json); otherwise an error.
// With config.video, `video` renders every clip (required then).
CorpusSummary WriteSyntheticCorpus(const std::string& output, const SyntheticCorpusConfig& config,
                                   const ClipVideoWriter& video = {});

// The same pipeline for selected clips, in memory (tests): speakers' F0
// baselines come from the given clips only.
std::vector<SyntheticClip> GenerateClips(const std::vector<ClipSpec>& clips, uint64_t seed,
                                         int64_t threads = 1);

}  // namespace ethead::synth

#endif  // ETHEAD_SYNTH_SYNTHETIC_CORPUS_H_
