// Speech from text with libespeak-ng, with the phoneme timeline it spoke:
// espeak-ng synthesises at 22050 Hz in synchronous mode, a callback collects
// the samples and the espeakEVENT_PHONEME events (mnemonic and sample
// position), the signal is resampled to the front end's rate with libsoxr and
// the phoneme times are converted to seconds. libespeak-ng keeps global state
// and is not thread-safe: every call is serialised behind one mutex (the rest
// of the corpus pipeline runs in parallel around it). Its voice source also
// carries state from one utterance to the next, so each synthesis runs in a
// child process forked for it (a few milliseconds): the same text and
// settings give the same samples whatever was spoken before.
#ifndef ETHEAD_SYNTH_SPEECH_SYNTH_H_
#define ETHEAD_SYNTH_SPEECH_SYNTH_H_

#include <string>
#include <vector>

#include "ethead/core/rates.h"
#include "ethead/synth/visemes.h"

namespace ethead::synth {

// espeak-ng's voice and prosody parameters (espeak_SetVoiceByName and
// espeak_SetParameter units).
struct VoiceSettings {
  std::string voice = "en+m3";  // language + variant (espeak-ng-data/voices/!v)
  int rate_wpm = 175;           // espeakRATE, words per minute, 80..450
  int pitch = 50;               // espeakPITCH, base pitch 0..100
  int range = 50;               // espeakRANGE, pitch range 0..100
  int volume = 50;              // espeakVOLUME, 0..200 (espeak-ng clips above ~100)
  int word_gap = 0;             // espeakWORDGAP, extra pause between words in 10 ms units
};

struct SynthesizedSpeech {
  std::vector<float> audio;  // (N,) mono at sample_rate, in [-1, 1]
  int sample_rate = kSpeechRate;
  std::vector<PhonemeSegment> phonemes;  // contiguous, times in seconds, lead included
};

// Speaks `ssml` (plain text or SSML: <break time="200ms"/> makes a pause)
// with `voice`; `lead_s` seconds of silence go before espeak-ng's output and
// `trail_s` after it. The timeline covers the whole signal: a "_" segment for
// the lead, one segment per phoneme event (each ends where the next begins),
// the last one extended to the end. Throws ethead::Error for an unknown
// voice, missing espeak-ng data or an empty result.
SynthesizedSpeech SynthesizeSpeech(const std::string& ssml, const VoiceSettings& voice,
                                   int sample_rate = kSpeechRate, double lead_s = 0.15,
                                   double trail_s = 0.15);

// The version string of the linked libespeak-ng (for manifests).
std::string EspeakVersion();

}  // namespace ethead::synth

#endif  // ETHEAD_SYNTH_SPEECH_SYNTH_H_
