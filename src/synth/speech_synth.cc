#include "ethead/synth/speech_synth.h"

#include <espeak-ng/speak_lib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <mutex>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"

namespace ethead::synth {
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

void SetParam(espeak_PARAMETER p, int value, const char* name, std::string* error) {
  if (error->empty() && espeak_SetParameter(p, value, 0) != EE_OK)
    *error = StrCat("libespeak-ng rejected ", name, " = ", value);
}

// The output rate of libespeak-ng, once initialised in this process (which
// loads its data but speaks nothing, so children inherit a pristine state).
int g_rate = 0;

// Runs in the forked child: initialises libespeak-ng, speaks, fills `cap`;
// returns an error message or "". Returns the output rate in *rate.
std::string SynthesizeInChild(const std::string& ssml, const VoiceSettings& voice, Capture* cap,
                              int* rate) {
  *rate = g_rate;
  if (*rate <= 0)
    return "libespeak-ng could not initialise (is espeak-ng-data installed? Debian package "
           "espeak-ng-data)";
  espeak_SetSynthCallback(OnSynth);
  if (espeak_SetVoiceByName(voice.voice.c_str()) != EE_OK)
    return StrCat("libespeak-ng: unknown voice '", voice.voice,
                  "' (see `espeak-ng --voices` and the variants in espeak-ng-data/voices/!v)");
  std::string error;
  SetParam(espeakRATE, voice.rate_wpm, "rate", &error);
  SetParam(espeakPITCH, voice.pitch, "pitch", &error);
  SetParam(espeakRANGE, voice.range, "range", &error);
  SetParam(espeakVOLUME, voice.volume, "volume", &error);
  SetParam(espeakWORDGAP, voice.word_gap, "word gap", &error);
  if (!error.empty()) return error;
  g_capture = cap;
  const espeak_ERROR err = espeak_Synth(ssml.c_str(), ssml.size() + 1, 0, POS_CHARACTER, 0,
                                        espeakCHARS_UTF8 | espeakSSML, nullptr, nullptr);
  espeak_Synchronize();
  g_capture = nullptr;
  if (err != EE_OK)
    return StrCat("libespeak-ng failed to synthesise '", ssml, "' (error ", err, ")");
  return "";
}

// Pipe messages: little helpers over a byte string.
template <typename T>
void Put(std::string* out, const T& v) {
  out->append(reinterpret_cast<const char*>(&v), sizeof(T));
}
void PutString(std::string* out, const std::string& s) {
  Put<uint32_t>(out, static_cast<uint32_t>(s.size()));
  out->append(s);
}
class Reader {
 public:
  explicit Reader(const std::string& b) : b_(b) {}
  template <typename T>
  T Get() {
    ETHEAD_CHECK(pos_ + sizeof(T) <= b_.size(), "espeak-ng child: truncated reply");
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string GetString() {
    const uint32_t n = Get<uint32_t>();
    ETHEAD_CHECK(pos_ + n <= b_.size(), "espeak-ng child: truncated reply");
    std::string s = b_.substr(pos_, n);
    pos_ += n;
    return s;
  }

 private:
  const std::string& b_;
  size_t pos_ = 0;
};

// libespeak-ng keeps synthesis state across calls (its voice-source flutter
// and noise generators continue where the last utterance stopped), so the
// same text sounds slightly different the second time in one process. To
// make every call a pure function of its inputs, each synthesis runs in a
// child forked from this process, whose copy of the library has never
// spoken; the child sends the samples and events back through a pipe.
Capture SynthesizeIsolated(const std::string& ssml, const VoiceSettings& voice, int* rate) {
  std::lock_guard<std::mutex> lock(EspeakMutex());
  if (g_rate == 0)
    g_rate = espeak_Initialize(AUDIO_OUTPUT_SYNCHRONOUS, 0, nullptr,
                               espeakINITIALIZE_PHONEME_EVENTS | espeakINITIALIZE_DONT_EXIT);
  int fds[2];
  ETHEAD_CHECK(pipe(fds) == 0, "SynthesizeSpeech: pipe failed: ", std::strerror(errno));
  const pid_t pid = fork();
  if (pid < 0) {
    const int e = errno;
    close(fds[0]);
    close(fds[1]);
    ETHEAD_FAIL("SynthesizeSpeech: fork failed: ", std::strerror(e));
  }
  if (pid == 0) {  // the child: speak, reply, leave without running any destructor
    close(fds[0]);
    Capture cap;
    int r = 0;
    std::string msg;
    std::string error;
    try {
      error = SynthesizeInChild(ssml, voice, &cap, &r);
    } catch (const std::exception& e) {
      error = e.what();
    }
    PutString(&msg, error);
    Put<int32_t>(&msg, r);
    Put<uint64_t>(&msg, cap.samples.size());
    msg.append(reinterpret_cast<const char*>(cap.samples.data()),
               cap.samples.size() * sizeof(short));
    Put<uint64_t>(&msg, cap.events.size());
    for (const auto& e : cap.events) {
      PutString(&msg, e.phoneme);
      Put<int64_t>(&msg, e.sample);
    }
    size_t off = 0;
    while (off < msg.size()) {
      const ssize_t w = write(fds[1], msg.data() + off, msg.size() - off);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) _exit(2);
      off += static_cast<size_t>(w);
    }
    close(fds[1]);
    _exit(0);
  }
  close(fds[1]);
  std::string reply;
  char buf[65536];
  for (;;) {
    const ssize_t n = read(fds[0], buf, sizeof(buf));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    reply.append(buf, static_cast<size_t>(n));
  }
  close(fds[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  ETHEAD_CHECK(WIFEXITED(status) && WEXITSTATUS(status) == 0,
               "SynthesizeSpeech: the espeak-ng child process failed (status ", status, ")");
  Reader rd(reply);
  const std::string error = rd.GetString();
  ETHEAD_CHECK(error.empty(), error);
  *rate = rd.Get<int32_t>();
  Capture cap;
  cap.samples.resize(rd.Get<uint64_t>());
  for (short& x : cap.samples) x = rd.Get<short>();
  cap.events.resize(rd.Get<uint64_t>());
  for (auto& e : cap.events) {
    e.phoneme = rd.GetString();
    e.sample = rd.Get<int64_t>();
  }
  return cap;
}

}  // namespace

std::string EspeakVersion() {
  std::lock_guard<std::mutex> lock(EspeakMutex());
  const char* v = espeak_Info(nullptr);  // no initialisation, no synthesis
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
  int rate = 0;
  const Capture cap = SynthesizeIsolated(ssml, voice, &rate);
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
    const double end = k + 1 < cap.events.size()
                           ? lead_time + static_cast<double>(std::clamp<int64_t>(
                                             cap.events[k + 1].sample, 0, raw_n)) /
                                             rate
                           : total;
    push(cap.events[k].phoneme, std::max(start, prev_end), end);
  }
  if (ph.empty() || ph.back().end < total) push("_", prev_end, total);
  return out;
}

}  // namespace ethead::synth
