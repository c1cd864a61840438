#include "ethead/data/speech_synth.h"

#include <espeak-ng/speak_lib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <mutex>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"

namespace ethead::data {
namespace {

std::mutex& EspeakMutex() {
  static std::mutex mu;
  return mu;
}

// What one espeak_Synth call produced, filled by the callback.
struct Capture {
  std::vector<short> samples;
  struct Event {
    std::string phoneme;
    int64_t sample;
  };
  std::vector<Event> events;
};

// The capture of the synthesis in progress; only touched with the mutex held.
Capture* g_capture = nullptr;

int OnSynth(short* wav, int n, espeak_EVENT* events) {
  Capture* cap = g_capture;
  if (!cap) return 0;
  if (wav && n > 0) cap->samples.insert(cap->samples.end(), wav, wav + n);
  for (espeak_EVENT* e = events; e->type != espeakEVENT_LIST_TERMINATED; ++e) {
    if (e->type != espeakEVENT_PHONEME) continue;
    char name[9];
    std::memcpy(name, e->id.string, 8);
    name[8] = '\0';
    // `sample` is the event's position in samples from the start of this
    // message; audio_position (ms) is the coarser copy of it.
    const int64_t pos = e->sample > 0 ? e->sample : std::llround(e->audio_position * 22.05);
    cap->events.push_back({name, pos});
  }
  return 0;
}

// Initialises libespeak-ng once; returns its output rate. Call with the mutex held.
int EspeakRate() {
  static int rate = 0;
  if (rate == 0) {
    const int r = espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, nullptr,
                                    espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_DONT_EXIT);
    ETHEAD_CHECK(r > 0,
                 "libespeak-ng could not initialise (is espeak-ng-data installed? Debian package "
                 "espeak-ng-data)");
    espeak_SetSynthCallback(OnSynth);
    rate = r;
  }
  return rate;
}

void SetParam(espeak_PARAMETER p, int value, const char* name) {
  ETHEAD_CHECK(espeak_SetParameter(p, value, 0) == EE_OK, "libespeak-ng rejected ", name, " = ",
               value);
}

}  // namespace

std::string EspeakVersion() {
  std::lock_guard<std::mutex> lock(EspeakMutex());
  EspeakRate();
  const char* path = nullptr;
  const char* v = espeak_Info(&path);
  return v ? v : "unknown";
}

SynthesizedSpeech SynthesizeSpeech(const std::string& ssml, const VoiceSettings& voice,
                                   int sample_rate, double lead_s, double trail_s) {
  ETHEAD_CHECK(!ssml.empty(), "SynthesizeSpeech: empty text");
  ETHEAD_CHECK(sample_rate >= 8000, "SynthesizeSpeech: sample rate ", sample_rate, " below 8000");
  ETHEAD_CHECK(lead_s >= 0 && trail_s >= 0, "SynthesizeSpeech: negative padding");
  ETHEAD_CHECK(voice.rate_wpm >= 80 && voice.rate_wpm <= 450, "voice rate_wpm ", voice.rate_wpm,
               " outside 80..450");
  ETHEAD_CHECK(voice.pitch >= 0 && voice.pitch <= 100, "voice pitch ", voice.pitch,
               " outside 0..100");
  ETHEAD_CHECK(voice.range >= 0 && voice.range <= 100, "voice range ", voice.range,
               " outside 0..100");
  ETHEAD_CHECK(voice.volume >= 0 && voice.volume <= 200, "voice volume ", voice.volume,
               " outside 0..200");
  Capture cap;
  int rate = 0;
  {
    std::lock_guard<std::mutex> lock(EspeakMutex());
    rate = EspeakRate();
    ETHEAD_CHECK(espeak_SetVoiceByName(voice.voice.c_str()) == EE_OK, "libespeak-ng: unknown voice '",
                 voice.voice, "' (see `espeak-ng --voices` and the variants in espeak-ng-data/voices/!v)");
    SetParam(espeakRATE, voice.rate_wpm, "rate");
    SetParam(espeakPITCH, voice.pitch, "pitch");
    SetParam(espeakRANGE, voice.range, "range");
    SetParam(espeakVOLUME, voice.volume, "volume");
    SetParam(espeakWORDGAP, voice.word_gap, "word gap");
    g_capture = &cap;
    const espeak_ERROR err = espeak_Synth(ssml.c_str(), ssml.size() + 1, 0, POS_CHARACTER, 0,
                                          espeakCHARS_UTF8 | espeakSSML, nullptr, nullptr);
    espeak_Synchronize();
    g_capture = nullptr;
    ETHEAD_CHECK(err == EE_OK, "libespeak-ng failed to synthesise '", ssml, "' (error ", err, ")");
  }
  ETHEAD_CHECK(!cap.samples.empty() && !cap.events.empty(), "libespeak-ng produced no speech for '",
               ssml, "'");

  std::vector<float> raw(cap.samples.size());
  for (size_t i = 0; i < raw.size(); ++i) raw[i] = cap.samples[i] / 32768.0f;
  std::vector<float> speech = audio::Resample(raw, rate, sample_rate);
  SynthesizedSpeech out;
  out.sample_rate = sample_rate;
  const int64_t lead = std::llround(lead_s * sample_rate);
  const int64_t trail = std::llround(trail_s * sample_rate);
  out.audio.assign(lead, 0.0f);
  out.audio.insert(out.audio.end(), speech.begin(), speech.end());
  out.audio.insert(out.audio.end(), trail, 0.0f);
  const double total = static_cast<double>(out.audio.size()) / sample_rate;

  // Timeline: lead pause, then the events (each to the next), the last to the end.
  const double lead_time = static_cast<double>(lead) / sample_rate;
  std::vector<PhonemeSegment>& ph = out.phonemes;
  const int64_t raw_n = static_cast<int64_t>(raw.size());
  double prev_end = 0.0;
  auto push = [&](const std::string& name, double start, double end) {
    if (end <= start) return;
    ph.push_back({name, start, end});
    prev_end = end;
  };
  for (size_t k = 0; k < cap.events.size(); ++k) {
    const double start =
        lead_time + static_cast<double>(std::clamp<int64_t>(cap.events[k].sample, 0, raw_n)) / rate;
    if (k == 0) push("_", 0.0, start);
    const double end =
        k + 1 < cap.events.size()
            ? lead_time +
                  static_cast<double>(std::clamp<int64_t>(cap.events[k + 1].sample, 0, raw_n)) /
                      rate
            : total;
    push(cap.events[k].phoneme, std::max(start, prev_end), end);
  }
  if (ph.empty() || ph.back().end < total) push("_", prev_end, total);
  return out;
}

}  // namespace ethead::data
