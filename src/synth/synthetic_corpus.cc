#include "ethead/synth/synthetic_corpus.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include "ethead/audio/f0.h"
#include "ethead/audio/saliency.h"
#include "ethead/audio/write.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"
#include "ethead/data/protocols.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy.h"
#include "ethead/io/output_policy.h"

namespace ethead::synth {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kF0Hop = audio::kDefaultHopLength;  // the front end's frame grid
constexpr double kF0Rate = static_cast<double>(kCorpusSampleRate) / kF0Hop;
constexpr int kEspeakVolume = 50;  // espeak-ng clips internally above ~100; gain is ours

class Rng {
 public:
  Rng(uint64_t seed, uint64_t stream) : e_(MakeEngine(seed, stream)) {}
  double Uniform() { return static_cast<double>(e_() >> 11) * (1.0 / 9007199254740992.0); }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  double Normal() {  // Box-Muller: the same numbers with every standard library
    const double u1 = std::max(Uniform(), 1e-300), u2 = Uniform();
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * kPi * u2);
  }

 private:
  std::mt19937_64 e_;
};

// FNV-1a: a clip's random stream depends on its name only, not on the order
// or the thread that makes it.
uint64_t NameStream(const std::string& name) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
  return h;
}

// Low-pass noise of unit variance with time constant tau_s, `frames` long.
std::vector<double> SmoothNoise(Rng& rng, int64_t frames, double tau_s) {
  const double a = std::exp(-1.0 / (kCorpusFps * tau_s));
  const double b = std::sqrt(1 - a * a);
  std::vector<double> y(frames);
  double s = rng.Normal();
  for (int64_t n = 0; n < frames; ++n) {
    if (n > 0) s = a * s + b * rng.Normal();
    y[n] = s;
  }
  return y;
}

double Gauss(double x, double sigma) { return std::exp(-0.5 * (x / sigma) * (x / sigma)); }

std::string TwoDigits(int v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%02d", v);
  return buf;
}

// Mean of `track` (10 ms frames) over [t - half, t + half].
double WindowMean(const std::vector<float>& track, double t, double half) {
  const int64_t n = static_cast<int64_t>(track.size());
  const int64_t a = std::max<int64_t>(0, std::llround((t - half) * kF0Rate));
  const int64_t b = std::min<int64_t>(n - 1, std::llround((t + half) * kF0Rate));
  if (b < a) return 0.0;
  double s = 0;
  for (int64_t k = a; k <= b; ++k) s += track[k];
  return s / static_cast<double>(b - a + 1);
}

}  // namespace

const std::vector<std::string>& CorpusSentences() {
  static const std::vector<std::string> s = {
      "Kids are talking by the door.",      "Dogs are sitting by the door.",
      "Bob bought a map, | my mom paid.",   "Papa made a big pot of pasta.",
      "Mary might buy more apples.",        "The cat sat on a hot mat.",
      "Maybe Bob will come back by May.",   "Father saw a large barn.",
      "Bring the blue box home, | please.", "My palm is warm, | the air is calm.",
      "We sang a happy song at the park.",  "Time to move on, | my friend.",
      "Pam wants a big bowl of rice.",      "A bee buzzed above the garden.",
      "Open the window, | it is hot.",      "Mom called Bob about the party.",
      "The farmer parked by the barn.",     "Five brave men marched home.",
      "What a bad day, | I am so tired.",   "Bamboo boats float on the pond.",
      "Paul parked the car in the yard.",   "Move the map to the top shelf.",
      "Ma, | the baby wants milk.",         "Hot pasta tastes amazing.",
  };
  return s;
}

void SyntheticCorpusConfig::Validate() const {
  ETHEAD_CHECK(speakers >= 1 && speakers <= kMaxSpeakers, "speakers: expected 1..", kMaxSpeakers,
               " (RAVDESS's actor field), got ", speakers);
  const int64_t pool = static_cast<int64_t>(CorpusSentences().size());
  ETHEAD_CHECK(sentences >= 2 && sentences <= pool, "sentences: expected 2..", pool, ", got ",
               sentences);
  ETHEAD_CHECK(seed >= 0, "seed: expected >= 0, got ", seed);
  ETHEAD_CHECK(threads >= 1 && threads <= 256, "threads: expected 1..256, got ", threads);
  ETHEAD_CHECK(video_size >= 64 && video_size <= 1024, "video_size: expected 64..1024, got ",
               video_size);
}

SpeakerStyle MakeSpeaker(int actor, uint64_t seed) {
  ETHEAD_CHECK(actor >= 1 && actor <= kMaxSpeakers, "MakeSpeaker: actor ", actor, " outside 1..",
               kMaxSpeakers);
  Rng rng(seed, 0x5eed0000u + static_cast<uint64_t>(actor));
  SpeakerStyle s;
  s.actor = actor;
  s.male = actor % 2 == 1;
  static const char* kMale[] = {"m1", "m3", "m2", "m4", "m5", "m6", "m7", "m8"};
  static const char* kFemale[] = {"f1", "f3", "f2", "f4", "f5"};
  const int k = (actor - 1) / 2;
  s.voice.voice = std::string("en+") + (s.male ? kMale[k % 8] : kFemale[k % 5]);
  s.voice.pitch = static_cast<int>(std::lround((s.male ? 35 : 62) + rng.Uniform(-8, 8)));
  s.voice.range = static_cast<int>(std::lround(50 + rng.Uniform(-10, 10)));
  s.voice.rate_wpm = static_cast<int>(std::lround(170 + rng.Uniform(-12, 12)));
  s.voice.volume = kEspeakVolume;
  // Styles spread evenly over actors (golden-ratio sequence), jittered by the seed.
  const double u = std::fmod((actor - 1) * 0.6180339887498949 + rng.Uniform(0, 0.1), 1.0);
  s.head_style = 0.5 + 1.1 * u;
  s.nod_share = rng.Uniform(0.3, 0.7);
  s.turn_side = rng.Uniform() < 0.5 ? -1 : 1;
  s.shape.resize(flame::kNumShape);
  for (int64_t i = 0; i < flame::kNumShape; ++i)
    s.shape[i] = static_cast<float>(
        std::clamp(rng.Normal() / (1.0 + static_cast<double>(i) / 8.0), -2.5, 2.5));
  return s;
}

EmotionStyle GetEmotionStyle(int emotion, int intensity) {
  ETHEAD_CHECK(emotion >= 1 && emotion <= 8, "emotion ", emotion, " outside 1..8");
  ETHEAD_CHECK(intensity == 1 || (intensity == 2 && emotion != 1), "intensity ", intensity,
               " for emotion ", emotion, ": expected 1, or 2 for a non-neutral emotion");
  // pitch, range, rate, volume, pause | artic, smile, brow, frown, sneer, squint, brow_sal |
  // head_gain, head_pitch, head_yaw, head_roll, tremor
  static const EmotionStyle kTable[8] = {
      {0, 0, 1.00, 1.00, 100, 1.00, 0.0, 0.0, 0.0, 0.0, 0.0, 0.15, 0.8, 0.00, 0.00, 0.00, 0},
      {-3, -10, 0.92, 0.80, 180, 0.85, 0.25, 0.0, 0.0, 0.0, 0.1, 0.10, 0.5, 0.02, 0.0, 0.02, 0},
      {8, 15, 1.08, 1.15, 80, 1.10, 1.2, 0.3, 0.0, 0.0, 0.6, 0.35, 1.3, -0.02, 0.0, 0.04, 0},
      {-8, -15, 0.82, 0.65, 260, 0.75, -0.6, 0.4, 0.5, 0.0, 0.0, 0.10, 0.4, 0.10, 0.0, -0.02, 0},
      {4, 12, 1.10, 1.45, 60, 1.15, -0.3, -0.3, 1.5, 0.2, 0.5, 0.05, 1.5, 0.05, 0.0, 0.0, 0},
      {14, 5, 1.15, 0.90, 200, 0.90, -0.2, 1.2, 0.6, 0.0, 0.0, 0.40, 1.0, -0.03, 0.03, 0.0, 0.006},
      {-5, 5, 0.88, 1.00, 220, 0.90, -0.2, -0.2, 1.0, 1.0, 0.8, 0.10, 0.9, -0.04, 0.07, 0.03, 0},
      {16, 22, 1.00, 1.20, 120, 1.20, 0.1, 1.3, 0.0, 0.0, 0.0, 0.35, 1.4, -0.06, 0.0, 0.0, 0},
  };
  EmotionStyle e = kTable[emotion - 1];
  if (intensity == 2) {
    const EmotionStyle& n = kTable[0];
    const double k = kStrongGain;
    auto scale = [&](double v, double neutral) { return neutral + k * (v - neutral); };
    e.pitch_shift = scale(e.pitch_shift, n.pitch_shift);
    e.range_shift = scale(e.range_shift, n.range_shift);
    e.rate_factor = scale(e.rate_factor, n.rate_factor);
    e.volume_factor = scale(e.volume_factor, n.volume_factor);
    e.pause_ms = scale(e.pause_ms, n.pause_ms);
    e.articulation = scale(e.articulation, n.articulation);
    e.smile = scale(e.smile, n.smile);
    e.brow_raise = scale(e.brow_raise, n.brow_raise);
    e.frown = scale(e.frown, n.frown);
    e.sneer = scale(e.sneer, n.sneer);
    e.squint = scale(e.squint, n.squint);
    e.head_gain = std::pow(e.head_gain, k);  // a factor: scaled in the log domain
    e.head_pitch *= k;
    e.head_yaw *= k;
    e.head_roll *= k;
    e.tremor *= k;
  }
  return e;
}

std::vector<ClipSpec> PlanCorpus(const SyntheticCorpusConfig& config) {
  config.Validate();
  std::vector<ClipSpec> clips;
  for (int a = 1; a <= config.speakers; ++a) {
    int combo = 0;
    for (int e = 1; e <= 8; ++e)
      for (int i = 1; i <= (e == 1 ? 1 : 2); ++i, ++combo)
        for (int s = 1; s <= 2; ++s)
          for (int r = 1; r <= 2; ++r) {
            ClipSpec c;
            c.emotion = e;
            c.intensity = i;
            c.statement = s;
            c.repetition = r;
            c.actor = a;
            // Statement 01 speaks the even pool sentences, 02 the odd ones.
            const int group = static_cast<int>((config.sentences - (s - 1) + 1) / 2);
            c.sentence = 2 * ((a - 1 + combo) % group) + (s - 1);
            c.name = "03-01-" + TwoDigits(e) + "-" + TwoDigits(i) + "-" + TwoDigits(s) + "-" +
                     TwoDigits(r) + "-" + TwoDigits(a);
            clips.push_back(c);
          }
  }
  return clips;
}

ClipSpeech SpeakClip(const ClipSpec& spec, const SpeakerStyle& speaker, uint64_t seed) {
  const EmotionStyle e = GetEmotionStyle(spec.emotion, spec.intensity);
  ETHEAD_CHECK(spec.sentence >= 0 && spec.sentence < static_cast<int>(CorpusSentences().size()),
               spec.name, ": sentence ", spec.sentence, " outside the pool");
  Rng rng(seed, NameStream(spec.name) ^ 0x9e3779b97f4a7c15ull);
  VoiceSettings v = speaker.voice;
  // Repetitions differ a little, as a person's do.
  v.pitch = std::clamp(static_cast<int>(std::lround(v.pitch + e.pitch_shift + rng.Uniform(-2, 2))),
                       0, 100);
  v.range = std::clamp(static_cast<int>(std::lround(v.range + e.range_shift + rng.Uniform(-3, 3))),
                       0, 100);
  v.rate_wpm = std::clamp(
      static_cast<int>(std::lround(v.rate_wpm * e.rate_factor * rng.Uniform(0.97, 1.03))), 80, 450);
  const int pause = static_cast<int>(std::lround(std::max(0.0, e.pause_ms + rng.Uniform(-20, 20))));
  std::string text;
  for (char c : CorpusSentences()[spec.sentence]) {
    if (c == '|') {
      text += "<break time=\"" + std::to_string(pause) + "ms\"/>";
    } else {
      text += c;
    }
  }
  SynthesizedSpeech s = SynthesizeSpeech(text, v, kCorpusSampleRate, 0.2, 0.2);
  // Amplitude: the emotion's factor, limited so that the peak stays below 0.98.
  float peak = 0;
  for (float x : s.audio) peak = std::max(peak, std::abs(x));
  double gain = e.volume_factor * rng.Uniform(0.95, 1.05);
  if (peak * gain > 0.98) gain = 0.98 / peak;
  for (float& x : s.audio) x = static_cast<float>(x * gain);
  const std::vector<int16_t> pcm = audio::QuantizePcm16(s.audio);
  ClipSpeech out;
  out.text = text;
  out.audio.resize(pcm.size());
  for (size_t i = 0; i < pcm.size(); ++i) out.audio[i] = pcm[i] / 32767.0f;
  out.phonemes = std::move(s.phonemes);
  return out;
}

std::vector<std::pair<double, double>> FindPitchAccents(const std::vector<float>& f0,
                                                        double speaker_log_f0_std) {
  const int64_t n = static_cast<int64_t>(f0.size());
  const double sd = std::max(speaker_log_f0_std, 0.02);
  // Smoothed log F0 over voiced frames (5-frame mean of voiced neighbours).
  std::vector<double> lf(n, 0.0);
  std::vector<char> voiced(n, 0);
  std::vector<double> values;
  for (int64_t k = 0; k < n; ++k) {
    double s = 0;
    int c = 0;
    for (int64_t j = std::max<int64_t>(0, k - 2); j <= std::min(n - 1, k + 2); ++j)
      if (f0[j] > 0) s += std::log(f0[j]), ++c;
    if (f0[k] > 0 && c > 0) {
      lf[k] = s / c;
      voiced[k] = 1;
      values.push_back(lf[k]);
    }
  }
  std::vector<std::pair<double, double>> out;
  if (values.size() < 5) return out;
  std::vector<double> sorted = values;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double median = sorted[sorted.size() / 2];
  // Candidates: local maxima over +-150 ms, high enough; then greedy by height.
  struct Cand {
    double height;
    int64_t k;
  };
  std::vector<Cand> cands;
  for (int64_t k = 0; k < n; ++k) {
    if (!voiced[k]) continue;
    const double z = (lf[k] - median) / sd;
    if (z < 0.3) continue;
    bool is_max = true;
    for (int64_t j = std::max<int64_t>(0, k - 15); j <= std::min(n - 1, k + 15) && is_max; ++j)
      if (voiced[j] && (lf[j] > lf[k] || (lf[j] == lf[k] && j < k))) is_max = false;
    if (is_max) cands.push_back({z, k});
  }
  std::sort(cands.begin(), cands.end(), [](const Cand& a, const Cand& b) {
    return a.height != b.height ? a.height > b.height : a.k < b.k;
  });
  std::vector<int64_t> taken;
  for (const Cand& c : cands) {
    bool far = true;
    for (int64_t t : taken) far = far && std::abs(t - c.k) >= 25;
    if (!far) continue;
    taken.push_back(c.k);
    out.push_back({c.k / kF0Rate, c.height});
  }
  std::sort(out.begin(), out.end());
  return out;
}

MotionRanges CorpusMotionRanges() { return MotionRanges{}; }

flame::FlameSequence GenerateMotion(const MotionInputs& in, std::vector<double>* accents_out) {
  ETHEAD_CHECK(in.spec && in.speaker, "GenerateMotion: spec and speaker are required");
  ETHEAD_CHECK(in.frames > 0, in.spec->name, ": no frames to generate");
  const ClipSpec& spec = *in.spec;
  const SpeakerStyle& sp = *in.speaker;
  const EmotionStyle e = GetEmotionStyle(spec.emotion, spec.intensity);
  const MotionRanges range = CorpusMotionRanges();
  const int64_t T = in.frames;
  Rng rng(in.seed, NameStream(spec.name));

  const std::vector<ArticulationTarget> lips = ArticulateLips(in.phonemes, T, kCorpusFps);
  const ArticulationTarget rest = RestTarget();
  const auto accents = FindPitchAccents(in.f0, in.speaker_log_f0_std);
  if (accents_out) {
    accents_out->clear();
    for (const auto& a : accents) accents_out->push_back(a.first);
  }

  at::Tensor exp = at::zeros({T, flame::kNumExpression}, at::kFloat);
  at::Tensor jaw = at::zeros({T, 3}, at::kFloat);
  at::Tensor neck = at::zeros({T, 3}, at::kFloat);
  auto ex = exp.accessor<float, 2>();
  auto ja = jaw.accessor<float, 2>();
  auto ne = neck.accessor<float, 2>();

  // Noise streams, drawn in a fixed order.
  std::vector<std::vector<double>> face_noise(20);
  for (auto& v : face_noise) v = SmoothNoise(rng, T, 0.3);
  const std::vector<double> jaw_noise = SmoothNoise(rng, T, 0.1);
  const std::vector<double> jaw_side_y = SmoothNoise(rng, T, 0.4);
  const std::vector<double> jaw_side_z = SmoothNoise(rng, T, 0.4);
  std::vector<std::vector<double>> drift(3);
  for (auto& v : drift) v = SmoothNoise(rng, T, 0.8);
  const double tremor_phase = rng.Uniform(0, 2 * kPi);

  const double g = e.articulation;
  const double head_amp = 0.06 * sp.head_style * e.head_gain;
  const double drift_amp = 0.02 * sp.head_style * std::sqrt(e.head_gain);
  auto clampf = [](double v, double lo, double hi) {
    return static_cast<float>(std::clamp(v, lo, hi));
  };

  for (int64_t n = 0; n < T; ++n) {
    const double t = n / kCorpusFps;
    const ArticulationTarget& l = lips[n];
    // Smoothed saliency over 250 ms, capped: the brows follow emphasis.
    const double sal = std::min(2.0, WindowMean(in.saliency, t, 0.125));

    // Mouth: articulation around rest, scaled by the emotion; closures keep
    // their pressing whatever the emotion.
    const double jaw_open = rest.jaw + g * (l.jaw - rest.jaw) + 0.004 * jaw_noise[n];
    ja[n][0] = clampf(jaw_open, range.jaw_open_min, range.jaw_open_max);
    ja[n][1] = clampf(0.006 * jaw_side_y[n], -range.jaw_side, range.jaw_side);
    ja[n][2] = clampf(0.006 * jaw_side_z[n], -range.jaw_side, range.jaw_side);
    double c[20] = {0};
    c[0] = g * l.open;
    c[1] = g * l.spread + e.smile;
    c[2] = e.brow_raise + e.brow_saliency * sal;
    c[3] = g * l.pucker;
    c[4] = e.frown * (1.0 + 0.1 * sal);
    c[5] = l.press;
    c[7] = e.sneer;
    c[9] = e.squint * (1.0 + 0.1 * sal);
    for (int k = 0; k < 10; ++k) c[k] += 0.02 * face_noise[k][n];
    for (int k = 10; k < 20; ++k) c[k] = 0.08 * face_noise[k][n];
    for (int k = 0; k < 20; ++k) ex[n][k] = clampf(c[k], -range.exp_abs, range.exp_abs);

    // Head: posture, accent nods and turns, drift, tremor.
    double pitch = e.head_pitch, yaw = e.head_yaw * sp.turn_side, roll = e.head_roll;
    for (size_t j = 0; j < accents.size(); ++j) {
      const double ta = accents[j].first;
      if (std::abs(t - ta) > 1.0) continue;
      const double amp = head_amp * (0.5 + 0.5 * std::min(accents[j].second, 3.0));
      const double side = (j % 2 == 0 ? 1.0 : -1.0) * sp.turn_side;
      pitch += amp * 2 * sp.nod_share * Gauss(t - ta - 0.05, 0.1);
      yaw += amp * 2 * (1 - sp.nod_share) * side * Gauss(t - ta, 0.22);
      roll += 0.3 * amp * side * Gauss(t - ta, 0.22);
    }
    pitch += drift_amp * drift[0][n];
    yaw += drift_amp * drift[1][n];
    roll += 0.5 * drift_amp * drift[2][n];
    const double tr = e.tremor * std::sin(2 * kPi * 5.0 * t + tremor_phase);
    pitch += tr;
    yaw += 0.7 * tr;
    ne[n][0] = clampf(pitch, -range.neck_abs, range.neck_abs);
    ne[n][1] = clampf(yaw, -range.neck_abs, range.neck_abs);
    ne[n][2] = clampf(roll, -range.neck_abs, range.neck_abs);
  }
  flame::FlameSequence seq;
  seq.exp = exp;
  seq.jaw = jaw;
  seq.neck = neck;
  seq.shape = at::tensor(sp.shape, at::kFloat);
  seq.fps = kCorpusFps;
  return seq;
}

namespace {

// Runs fn(i) for i in [0, n) on `threads` workers; rethrows the first error.
void ParallelFor(int64_t n, int64_t threads, const std::function<void(int64_t)>& fn) {
  std::atomic<int64_t> next{0};
  std::exception_ptr error;
  std::mutex error_mu;
  auto worker = [&] {
    for (;;) {
      const int64_t i = next.fetch_add(1);
      if (i >= n) return;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mu);
        if (!error) error = std::current_exception();
        next.store(n);
        return;
      }
    }
  };
  const int64_t k = std::max<int64_t>(1, std::min(threads, n));
  std::vector<std::thread> pool;
  for (int64_t t = 1; t < k; ++t) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (error) std::rethrow_exception(error);
}

std::vector<SyntheticClip> Generate(const std::vector<ClipSpec>& clips, uint64_t seed,
                                    int64_t threads, Progress* progress) {
  std::map<int, SpeakerStyle> speakers;
  for (const ClipSpec& c : clips)
    if (!speakers.count(c.actor)) speakers.emplace(c.actor, MakeSpeaker(c.actor, seed));
  const int64_t n = static_cast<int64_t>(clips.size());
  std::vector<SyntheticClip> out(n);
  std::vector<std::vector<float>> f0(n);
  const audio::F0Tracker tracker(audio::F0Config{}, kCorpusSampleRate);
  // Speech and F0 (the synthesis inside is serialised).
  ParallelFor(n, threads, [&](int64_t i) {
    SyntheticClip& clip = out[i];
    clip.spec = clips[i];
    ClipSpeech speech = SpeakClip(clip.spec, speakers.at(clip.spec.actor), seed);
    clip.text = std::move(speech.text);
    clip.audio = std::move(speech.audio);
    clip.phonemes = std::move(speech.phonemes);
    f0[i] = tracker.Compute(clip.audio).f0;
    if (progress) progress->Advance();
  });
  // Speaker baselines over all their clips, in clip order (deterministic sums).
  std::map<int, audio::LogF0StatsAccumulator> acc;
  for (int64_t i = 0; i < n; ++i) acc[clips[i].actor].Add(f0[i]);
  std::map<int, audio::LogF0Stats> stats;
  for (const auto& [actor, a] : acc) stats[actor] = a.Get();
  // Motion.
  ParallelFor(n, threads, [&](int64_t i) {
    SyntheticClip& clip = out[i];
    const audio::LogF0Stats& st = stats.at(clip.spec.actor);
    MotionInputs in;
    in.spec = &clip.spec;
    in.speaker = &speakers.at(clip.spec.actor);
    in.phonemes = clip.phonemes;
    in.frames =
        std::llround(static_cast<double>(clip.audio.size()) / kCorpusSampleRate * kCorpusFps);
    in.f0 = f0[i];
    in.saliency = audio::SaliencyProfile(f0[i], st);
    in.speaker_log_f0_std = st.std > 1e-6 ? st.std : 0.15;
    in.seed = seed;
    clip.motion = GenerateMotion(in, &clip.accents);
    if (progress) progress->Advance();
  });
  return out;
}

std::string AnnotationTsv(const SyntheticClip& clip) {
  std::ostringstream os;
  os << "phoneme\tstart_s\tend_s\tviseme\n";
  char buf[128];
  for (const PhonemeSegment& p : clip.phonemes) {
    std::snprintf(buf, sizeof(buf), "\t%.6f\t%.6f\t", p.start, p.end);
    os << p.phoneme << buf << VisemeClassName(ClassifyPhoneme(p.phoneme)) << "\n";
  }
  return os.str();
}

Json EmotionJson(int e, int i) {
  const EmotionStyle s = GetEmotionStyle(e, i);
  return Json{{"emotion", data::RavdessEmotionName(e)},
              {"intensity", i},
              {"pitch_shift", s.pitch_shift},
              {"range_shift", s.range_shift},
              {"rate_factor", s.rate_factor},
              {"volume_factor", s.volume_factor},
              {"pause_ms", s.pause_ms},
              {"articulation", s.articulation},
              {"smile", s.smile},
              {"brow_raise", s.brow_raise},
              {"frown", s.frown},
              {"sneer", s.sneer},
              {"squint", s.squint},
              {"brow_saliency", s.brow_saliency},
              {"head_gain", s.head_gain},
              {"head_pitch", s.head_pitch},
              {"head_yaw", s.head_yaw},
              {"head_roll", s.head_roll},
              {"tremor", s.tremor}};
}

}  // namespace

std::vector<SyntheticClip> GenerateClips(const std::vector<ClipSpec>& clips, uint64_t seed,
                                         int64_t threads) {
  return Generate(clips, seed, threads, nullptr);
}

CorpusSummary WriteSyntheticCorpus(const std::string& output, const SyntheticCorpusConfig& config,
                                   const ClipVideoWriter& video) {
  config.Validate();
  ETHEAD_CHECK(!config.video || video, output,
               ": videos were requested but no video writer is available");
  namespace fs = std::filesystem;
  // Before any work: only a new, empty or earlier corpus folder is replaced.
  io::CheckOutputFolder(output, "manifest.json");
  const auto start = std::chrono::steady_clock::now();
  const std::vector<ClipSpec> plan = PlanCorpus(config);
  const int64_t n = static_cast<int64_t>(plan.size());
  Progress progress("synth", 3 * n + (config.video ? n : 0), "steps");
  const uint64_t seed = static_cast<uint64_t>(config.seed);
  std::vector<SyntheticClip> clips = Generate(plan, seed, config.threads, &progress);

  io::AtomicDirectory dir(output);
  for (int a = 1; a <= config.speakers; ++a) io::MakeDirs(dir.Path("Actor_" + TwoDigits(a)));
  io::MakeDirs(dir.Path("annotations"));
  ParallelFor(n, config.threads, [&](int64_t i) {
    const SyntheticClip& c = clips[i];
    const std::string actor = "Actor_" + TwoDigits(c.spec.actor);
    audio::WriteWav16(dir.Path(actor + "/" + c.spec.name + ".wav"), c.audio, kCorpusSampleRate);
    flame::WriteFlameSequence(dir.Path(actor + "/" + c.spec.name + ".npz"), c.motion);
    io::WriteFileAtomic(dir.Path("annotations/" + c.spec.name + ".tsv"), AnnotationTsv(c));
    progress.Advance();
  });
  flame::WriteSyntheticFlame(dir.Path("flame"), 0);
  if (config.video) {
    for (int64_t i = 0; i < n; ++i) {  // one renderer at a time
      const SyntheticClip& c = clips[i];
      const std::string wav = dir.Path("videos/" + c.spec.name + ".wav");
      audio::WriteWav16(wav, c.audio, kCorpusSampleRate);
      video(c.motion, wav, dir.Path("videos/" + c.spec.name + ".mp4"));
      progress.Advance();
    }
  }

  // The manifest: everything needed to read and to understand the corpus.
  Json m;
  m["generator"] = "ethead synthetic corpus 1";
  m["espeak_ng"] = EspeakVersion();
  m["config"] = ToJson(config);
  m["config"].erase("threads");  // does not change the result
  m["fps"] = kCorpusFps;
  m["sample_rate"] = kCorpusSampleRate;
  m["flame_model"] = "flame/model.npz";
  m["flame_regions"] = "flame/regions.npz";
  Json speakers = Json::array();
  for (int a = 1; a <= config.speakers; ++a) {
    const SpeakerStyle s = MakeSpeaker(a, seed);
    speakers.push_back({{"actor", a},
                        {"gender", s.male ? "male" : "female"},
                        {"voice", s.voice.voice},
                        {"pitch", s.voice.pitch},
                        {"range", s.voice.range},
                        {"rate_wpm", s.voice.rate_wpm},
                        {"head_style", s.head_style},
                        {"nod_share", s.nod_share},
                        {"turn_side", s.turn_side}});
  }
  m["speakers"] = speakers;
  Json emotions = Json::array();
  for (int e = 1; e <= 8; ++e)
    for (int i = 1; i <= (e == 1 ? 1 : 2); ++i) emotions.push_back(EmotionJson(e, i));
  m["emotions"] = emotions;
  m["sentences"] = Json(std::vector<std::string>(CorpusSentences().begin(),
                                                 CorpusSentences().begin() + config.sentences));
  Json list = Json::array();
  CorpusSummary summary;
  for (const SyntheticClip& c : clips) {
    const std::string actor = "Actor_" + TwoDigits(c.spec.actor);
    const double duration = static_cast<double>(c.audio.size()) / kCorpusSampleRate;
    Json j = {{"name", c.spec.name},
              {"wav", actor + "/" + c.spec.name + ".wav"},
              {"npz", actor + "/" + c.spec.name + ".npz"},
              {"annotation", "annotations/" + c.spec.name + ".tsv"},
              {"actor", c.spec.actor},
              {"emotion", data::RavdessEmotionName(c.spec.emotion)},
              {"intensity", c.spec.intensity},
              {"statement", c.spec.statement},
              {"repetition", c.spec.repetition},
              {"sentence", c.spec.sentence},
              {"text", CorpusSentences()[c.spec.sentence]},
              {"duration_s", duration},
              {"frames", c.motion.frames()},
              {"accents_s", c.accents}};
    if (config.video) j["video"] = "videos/" + c.spec.name + ".mp4";
    list.push_back(j);
    summary.audio_seconds += duration;
  }
  m["clips"] = list;
  io::WriteFileAtomic(dir.Path("manifest.json"), m.dump(1) + "\n");
  dir.Commit();
  progress.Finish();
  summary.clips = n;
  summary.elapsed_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace ethead::synth
