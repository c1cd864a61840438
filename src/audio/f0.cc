#include "ethead/audio/f0.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"
#include "fftw_planner.h"

namespace ethead::audio {
namespace {

struct Candidate {
  double frequency = 0.0;  // 0: the unvoiced candidate
  double strength = 0.0;
  int lag = 0;         // integer lag of the autocorrelation peak
  double log2f = 0.0;  // log2(frequency), for the transition costs
};

// Half-width of the windowed sinc used to refine peaks (samples).
constexpr int kRefineDepth = 30;

// Windowed-sinc interpolation of r at fractional lag x, using `depth` samples
// on each side. `r` is indexed from -offset so small lags can look left of 0.
double SincInterpolate(const double* r, int lo, int hi, double x, int depth) {
  const int left_mid = static_cast<int>(std::floor(x));
  const double frac = x - left_mid;
  if (frac == 0.0) return r[left_mid];
  const double phase = M_PI / (depth + 0.5);
  // sin(pi (x - i)) only changes sign from one i to the next.
  const double s0 = std::sin(M_PI * frac);
  double sum = 0.0;
  // Left side: i = left_mid - k, distance d = frac + k.
  {
    double c = std::cos(phase * frac), s = std::sin(phase * frac);
    const double cb = std::cos(phase), sb = std::sin(phase);
    double sign = 1.0;
    for (int k = 0; k < depth && left_mid - k >= lo; ++k) {
      const double d = frac + k;
      sum += r[left_mid - k] * sign * s0 / (M_PI * d) * (0.5 + 0.5 * c);
      const double c2 = c * cb - s * sb;
      s = s * cb + c * sb;
      c = c2;
      sign = -sign;
    }
  }
  // Right side: i = left_mid + 1 + k, distance d = 1 - frac + k.
  {
    const double d0 = 1.0 - frac;
    double c = std::cos(phase * d0), s = std::sin(phase * d0);
    const double cb = std::cos(phase), sb = std::sin(phase);
    double sign = 1.0;
    for (int k = 0; k < depth && left_mid + 1 + k <= hi; ++k) {
      const double d = d0 + k;
      sum += r[left_mid + 1 + k] * sign * s0 / (M_PI * d) * (0.5 + 0.5 * c);
      const double c2 = c * cb - s * sb;
      s = s * cb + c * sb;
      c = c2;
      sign = -sign;
    }
  }
  return sum;
}

double LogSumExp(const double* v, int n) {
  double m = -std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) m = std::max(m, v[i]);
  if (!std::isfinite(m)) return m;
  double s = 0.0;
  for (int i = 0; i < n; ++i) s += std::exp(v[i] - m);
  return m + std::log(s);
}

// What the constructor derives from the config and the sample rate, shared by
// every Compute() call (F0Tracker::Impl is this; the steps below take it).
struct Analysis {
  int sample_rate = 0;
  int half_window = 0, window_len = 0;  // window: samples [c + 1 - half, c + half]
  int period = 0, half_period = 0;      // longest period in samples, and half of it
  int max_lag = 0, interp_max = 0, nfft = 0;
  std::vector<double> window, window_r;  // Hann window and its normalised autocorrelation
  fftwf_plan forward = nullptr, backward = nullptr;
};

// The candidates of every frame and each frame's intensity (local peak over
// the global one): what the per-frame analysis hands to the path search.
struct Lattice {
  std::vector<std::vector<Candidate>> cands;
  std::vector<double> intensity;
};

// Sample i of the signal, zero outside [0, n): frames near the ends reach
// past the signal.
double Sample(const float* x, int64_t n, int64_t i) { return i >= 0 && i < n ? double(x[i]) : 0.0; }

// Peak of |x - mean| over the whole signal: the silence threshold and each
// frame's intensity are relative to it.
double GlobalPeak(const float* x, int64_t n) {
  double mean = 0.0;
  for (int64_t i = 0; i < n; ++i) mean += x[i];
  mean /= n;
  double global_peak = 0.0;
  for (int64_t i = 0; i < n; ++i) global_peak = std::max(global_peak, std::abs(x[i] - mean));
  return global_peak;
}

// Writes the frame centred on `centre` into fr[0, nfft): mean-removed (the
// local mean over one longest period to both sides, so a DC offset or slow
// drift does not pass for periodicity), Hann-windowed and zero-padded for the
// FFT. Returns the frame's peak |value| within half a longest period of the
// centre, its loudness for the voicing decision.
double WindowFrame(const Analysis& m, const float* x, int64_t n, int64_t centre, float* fr) {
  double local_mean = 0.0;
  for (int64_t i = centre + 1 - m.period; i <= centre + m.period; ++i)
    local_mean += Sample(x, n, i);
  local_mean /= 2.0 * m.period;
  const int64_t start = centre + 1 - m.half_window;
  double local_peak = 0.0;
  const int peak_lo = std::max(0, m.half_window - m.half_period);
  const int peak_hi = std::min(m.window_len - 1, m.half_window + m.half_period - 1);
  for (int j = 0; j < m.window_len; ++j) {
    const double v = (Sample(x, n, start + j) - local_mean) * m.window[j];
    fr[j] = static_cast<float>(v);
    if (j >= peak_lo && j <= peak_hi) local_peak = std::max(local_peak, std::abs(v));
  }
  std::fill(fr + m.window_len, fr + m.nfft, 0.0f);
  return local_peak;
}

// The frame's normalised autocorrelation r[-interp_max, interp_max] (r[0] = 1;
// negative lags mirror positive ones, so sinc interpolation near small lags
// can look across lag 0): the inverse FFT of the power spectrum of the
// windowed frame in `fr`, divided by the window's own autocorrelation so that
// the taper does not bias long lags down (Boersma's correction). `fr` and
// `cplx` are the FFT buffers and are overwritten. False when the frame has no
// energy: it then has no voiced candidates.
bool NormalisedAutocorrelation(const Analysis& m, float* fr, float* cplx, double* r) {
  fftwf_execute_dft_r2c(m.forward, fr, reinterpret_cast<fftwf_complex*>(cplx));
  float* sp = cplx;
  for (int k = 0; k <= m.nfft / 2; ++k) {
    sp[2 * k] = sp[2 * k] * sp[2 * k] + sp[2 * k + 1] * sp[2 * k + 1];
    sp[2 * k + 1] = 0.0f;
  }
  fftwf_execute_dft_c2r(m.backward, reinterpret_cast<fftwf_complex*>(sp), fr);
  const double ac0 = fr[0];
  if (!(ac0 > 0)) return false;
  r[0] = 1.0;
  for (int i = 1; i <= m.interp_max; ++i) r[i] = r[-i] = fr[i] / (ac0 * m.window_r[i]);
  return true;
}

// Local maxima of r become voiced candidates (lag from a parabola through the
// peak, strength by sinc interpolation there), after fc's unvoiced
// candidate; past max_candidates - 1 of them the one with the lowest Praat
// score (strength with the octave cost) gives way, so the frame keeps its
// strongest peaks.
void AddPeakCandidates(const Analysis& m, const F0Config& c, const double* r,
                       std::vector<Candidate>* fc_out) {
  std::vector<Candidate>& fc = *fc_out;
  const double sr = m.sample_rate;
  const int n_voiced_max = c.max_candidates - 1;
  const double min_lag = sr / c.max_hz;
  for (int i = 2; i < m.max_lag && i < m.interp_max; ++i) {
    if (!(r[i] > 0.5 * c.voicing_threshold && r[i] > r[i - 1] && r[i] >= r[i + 1])) continue;
    const double dr = 0.5 * (r[i + 1] - r[i - 1]), d2r = 2.0 * r[i] - r[i - 1] - r[i + 1];
    const double lag = i + dr / d2r;
    if (lag <= min_lag) continue;  // above the ceiling
    double strength = SincInterpolate(r, -m.interp_max, m.interp_max, lag, 30);
    if (strength > 1.0) strength = 1.0 / strength;
    Candidate cand{sr / lag, strength, i};
    auto score = [&](const Candidate& k) {
      return k.strength - c.octave_cost * std::log2(c.min_hz / k.frequency);
    };
    if (static_cast<int>(fc.size()) - 1 < n_voiced_max) {
      fc.push_back(cand);
    } else {
      size_t weakest = 1;
      for (size_t k = 2; k < fc.size(); ++k)
        if (score(fc[k]) < score(fc[weakest])) weakest = k;
      if (score(cand) > score(fc[weakest])) fc[weakest] = cand;
    }
  }
}

// Refines each voiced candidate beyond the parabola: maximise the
// sinc-interpolated r within one sample of the integer peak by golden-section
// search (14 steps: 2.4e-3 samples), which sets its frequency and strength.
// A candidate that drifts above the pitch ceiling gets strength -1 and is
// never chosen.
void RefineCandidates(const Analysis& m, const F0Config& c, const double* r,
                      std::vector<Candidate>* fc_out) {
  std::vector<Candidate>& fc = *fc_out;
  const double sr = m.sample_rate;
  const double min_lag = sr / c.max_hz;
  for (size_t k = 1; k < fc.size(); ++k) {
    double a = fc[k].lag - 1.0, b = fc[k].lag + 1.0;
    const double g = 0.5 * (std::sqrt(5.0) - 1.0);
    auto f = [&](double l) {
      return SincInterpolate(r, -m.interp_max, m.interp_max, l, kRefineDepth);
    };
    double x1 = b - g * (b - a), x2 = a + g * (b - a);
    double f1 = f(x1), f2 = f(x2);
    for (int it = 0; it < 14; ++it) {
      if (f1 > f2) {
        b = x2;
        x2 = x1;
        f2 = f1;
        x1 = b - g * (b - a);
        f1 = f(x1);
      } else {
        a = x1;
        x1 = x2;
        f1 = f2;
        x2 = a + g * (b - a);
        f2 = f(x2);
      }
    }
    const double lag = f1 > f2 ? x1 : x2;
    double strength = std::max(f1, f2);
    if (strength > 1.0) strength = 1.0 / strength;
    if (lag > min_lag) {
      fc[k].frequency = sr / lag;
      fc[k].strength = strength;
    } else {
      fc[k].strength = -1.0;  // drifted above the ceiling: never chosen
    }
  }
}

// The per-frame analysis: every frame gets the unvoiced candidate, and its
// voiced candidates from the autocorrelation peaks unless the whole signal or
// the frame is silent (or has no energy).
Lattice FindCandidates(const Analysis& m, const F0Config& c, const float* x, int64_t n) {
  const int64_t frames = 1 + n / c.hop_length;
  const double global_peak = GlobalPeak(x, n);
  auto real = detail::FftwAlloc<float>(m.nfft);
  auto cplx = detail::FftwAlloc<float>(m.nfft + 2);
  std::vector<double> rbuf(2 * m.interp_max + 1, 0.0);
  double* r = rbuf.data() + m.interp_max;  // r[-interp_max .. interp_max]
  Lattice lattice;
  lattice.cands.resize(frames);
  lattice.intensity.assign(frames, 0.0);
  for (int64_t t = 0; t < frames; ++t) {
    std::vector<Candidate>& fc = lattice.cands[t];
    fc.push_back(Candidate{});  // unvoiced
    if (global_peak == 0.0) continue;
    const double local_peak = WindowFrame(m, x, n, t * c.hop_length, real.get());
    lattice.intensity[t] = local_peak > global_peak ? 1.0 : local_peak / global_peak;
    if (local_peak == 0.0) continue;
    if (!NormalisedAutocorrelation(m, real.get(), cplx.get(), r)) continue;
    AddPeakCandidates(m, c, r, &fc);
    RefineCandidates(m, c, r, &fc);
  }
  return lattice;
}

// Cost of going from candidate a in one frame to b in the next: Praat's
// voiced/unvoiced and octave-jump costs, scaled to a 10 ms step so that they
// mean the same at any hop.
struct TransitionCost {
  TransitionCost(const F0Config& c, double sr) {
    const double step_correction = 0.01 / (c.hop_length / sr);
    jump_cost = c.octave_jump_cost * step_correction;
    vuv_cost = c.voiced_unvoiced_cost * step_correction;
  }
  double operator()(const Candidate& a, const Candidate& b) const {
    const bool va = a.frequency > 0, vb = b.frequency > 0;
    if (va != vb) return vuv_cost;
    if (!va) return 0.0;
    return jump_cost * std::abs(a.log2f - b.log2f);
  }
  double jump_cost = 0.0, vuv_cost = 0.0;
};

// Each candidate's own score (Praat's): a voiced one its strength with the
// octave cost, the unvoiced one the voicing threshold plus the shortfall of
// the frame's intensity below the silence threshold. Also sets the voiced
// candidates' log2f, which the transition costs read.
std::vector<std::vector<double>> LocalScores(Lattice* lattice, const F0Config& c) {
  auto& cands = lattice->cands;
  const int64_t frames = static_cast<int64_t>(cands.size());
  std::vector<std::vector<double>> delta(frames);
  for (auto& fc : cands)
    for (auto& cd : fc)
      if (cd.frequency > 0) cd.log2f = std::log2(cd.frequency);
  for (int64_t t = 0; t < frames; ++t) {
    double unvoiced =
        c.silence_threshold <= 0
            ? 0.0
            : 2.0 - lattice->intensity[t] / (c.silence_threshold / (1.0 + c.voicing_threshold));
    unvoiced = c.voicing_threshold + std::max(0.0, unvoiced);
    delta[t].resize(cands[t].size());
    for (size_t k = 0; k < cands[t].size(); ++k) {
      const Candidate& cd = cands[t][k];
      delta[t][k] = cd.frequency > 0
                        ? cd.strength - c.octave_cost * std::log2(c.max_hz / cd.frequency)
                        : unvoiced;
    }
  }
  return delta;
}

// The F0 contour: the frequencies (0 for unvoiced) along the Viterbi path,
// the path of the highest total score less transition costs.
std::vector<float> BestPathF0(const std::vector<std::vector<Candidate>>& cands,
                              const std::vector<std::vector<double>>& delta,
                              const TransitionCost& transition) {
  const int64_t frames = static_cast<int64_t>(cands.size());
  std::vector<std::vector<double>> best(frames);
  std::vector<std::vector<int>> back(frames);
  best[0] = delta[0];
  back[0].assign(delta[0].size(), 0);
  for (int64_t t = 1; t < frames; ++t) {
    const auto& prev = cands[t - 1];
    const auto& cur = cands[t];
    best[t].resize(cur.size());
    back[t].resize(cur.size());
    for (size_t j = 0; j < cur.size(); ++j) {
      double top = -1e300;
      int arg = 0;
      for (size_t i = 0; i < prev.size(); ++i) {
        const double v = best[t - 1][i] - transition(prev[i], cur[j]);
        if (v > top) {
          top = v;
          arg = static_cast<int>(i);
        }
      }
      best[t][j] = top + delta[t][j];
      back[t][j] = arg;
    }
  }
  std::vector<float> f0(frames, 0.0f);
  int place = static_cast<int>(std::max_element(best[frames - 1].begin(), best[frames - 1].end()) -
                               best[frames - 1].begin());
  for (int64_t t = frames - 1; t >= 0; --t) {
    f0[t] = static_cast<float>(cands[t][place].frequency);
    place = back[t][place];
  }
  return f0;
}

// The voicing probability of every frame: forward-backward over the same
// lattice with scores / temperature as log-weights, the posterior mass of
// the frame's voiced candidates. A soft counterpart of the Viterbi decision.
std::vector<float> VoicingProbability(const std::vector<std::vector<Candidate>>& cands,
                                      const std::vector<std::vector<double>>& delta,
                                      const TransitionCost& transition, double temperature) {
  const int64_t frames = static_cast<int64_t>(cands.size());
  const double inv_t = 1.0 / temperature;
  std::vector<std::vector<double>> alpha(frames), beta(frames);
  std::vector<double> tmp;
  alpha[0].resize(cands[0].size());
  for (size_t k = 0; k < cands[0].size(); ++k) alpha[0][k] = delta[0][k] * inv_t;
  for (int64_t t = 1; t < frames; ++t) {
    alpha[t].resize(cands[t].size());
    tmp.resize(cands[t - 1].size());
    for (size_t j = 0; j < cands[t].size(); ++j) {
      for (size_t i = 0; i < cands[t - 1].size(); ++i)
        tmp[i] = alpha[t - 1][i] - transition(cands[t - 1][i], cands[t][j]) * inv_t;
      alpha[t][j] = LogSumExp(tmp.data(), static_cast<int>(tmp.size())) + delta[t][j] * inv_t;
    }
  }
  beta[frames - 1].assign(cands[frames - 1].size(), 0.0);
  for (int64_t t = frames - 2; t >= 0; --t) {
    beta[t].resize(cands[t].size());
    tmp.resize(cands[t + 1].size());
    for (size_t i = 0; i < cands[t].size(); ++i) {
      for (size_t j = 0; j < cands[t + 1].size(); ++j)
        tmp[j] = beta[t + 1][j] + delta[t + 1][j] * inv_t -
                 transition(cands[t][i], cands[t + 1][j]) * inv_t;
      beta[t][i] = LogSumExp(tmp.data(), static_cast<int>(tmp.size()));
    }
  }
  std::vector<float> voicing(frames, 0.0f);
  for (int64_t t = 0; t < frames; ++t) {
    tmp.resize(cands[t].size());
    for (size_t k = 0; k < cands[t].size(); ++k) tmp[k] = alpha[t][k] + beta[t][k];
    const double z = LogSumExp(tmp.data(), static_cast<int>(tmp.size()));
    double pv = 0.0;
    for (size_t k = 1; k < cands[t].size(); ++k) pv += std::exp(tmp[k] - z);
    voicing[t] = static_cast<float>(std::clamp(pv, 0.0, 1.0));
  }
  return voicing;
}

}  // namespace

void F0Config::Validate() const {
  auto bad = [](const char* key, const auto& value, const char* expected) {
    ETHEAD_FAIL("f0.", key, " = ", value, ": expected ", expected);
  };
  if (!(min_hz > 0)) bad("min_hz", min_hz, "a positive frequency in Hz");
  if (!(max_hz > min_hz)) bad("max_hz", max_hz, "> f0.min_hz");
  if (hop_length < 1) bad("hop_length", hop_length, ">= 1");
  if (!(periods_per_window >= 1)) bad("periods_per_window", periods_per_window, ">= 1");
  if (max_candidates < 2) bad("max_candidates", max_candidates, ">= 2");
  if (!(silence_threshold >= 0 && silence_threshold < 1))
    bad("silence_threshold", silence_threshold, "in [0, 1)");
  if (!(voicing_threshold > 0 && voicing_threshold < 1))
    bad("voicing_threshold", voicing_threshold, "in (0, 1)");
  if (!(octave_cost >= 0)) bad("octave_cost", octave_cost, ">= 0");
  if (!(octave_jump_cost >= 0)) bad("octave_jump_cost", octave_jump_cost, ">= 0");
  if (!(voiced_unvoiced_cost >= 0)) bad("voiced_unvoiced_cost", voiced_unvoiced_cost, ">= 0");
  if (!(voicing_temperature > 0)) bad("voicing_temperature", voicing_temperature, "> 0");
}

struct F0Tracker::Impl : Analysis {};

F0Tracker::F0Tracker(const F0Config& config, int sample_rate) : config_(config), impl_(new Impl) {
  config_.Validate();
  ETHEAD_CHECK(sample_rate > 0, "F0 tracker: sample rate must be positive, got ", sample_rate);
  ETHEAD_CHECK(config_.max_hz <= sample_rate / 2.0, "f0.max_hz = ", config_.max_hz,
               ": expected <= sample_rate / 2 = ", sample_rate / 2.0);
  Impl& m = *impl_;
  m.sample_rate = sample_rate;
  m.period = static_cast<int>(std::floor(sample_rate / config_.min_hz));
  m.half_period = m.period / 2 + 1;
  const int nsamp =
      static_cast<int>(std::floor(config_.periods_per_window / config_.min_hz * sample_rate));
  m.half_window = nsamp / 2 - 1;
  ETHEAD_CHECK(m.half_window >= 2,
               "F0 tracker: analysis window too short (f0.min_hz = ", config_.min_hz, ")");
  m.window_len = 2 * m.half_window;
  m.max_lag = std::min(static_cast<int>(std::floor(m.window_len / config_.periods_per_window)) + 2,
                       m.window_len);
  m.interp_max = m.window_len / 2;  // lags beyond half the window are too poorly estimated
  m.nfft = 1;
  while (m.nfft < m.window_len * 1.5) m.nfft *= 2;

  const int n = m.window_len;
  m.window.resize(n);
  for (int i = 0; i < n; ++i) m.window[i] = 0.5 - 0.5 * std::cos(2.0 * M_PI * (i + 1) / (n + 1));
  m.window_r.assign(n, 0.0);
  for (int lag = 0; lag < n; ++lag) {
    double s = 0.0;
    for (int i = 0; i + lag < n; ++i) s += m.window[i] * m.window[i + lag];
    m.window_r[lag] = s;
  }
  for (int lag = n - 1; lag >= 0; --lag) m.window_r[lag] /= m.window_r[0];

  std::lock_guard<std::mutex> lock(detail::FftwPlannerMutex());
  auto real = detail::FftwAlloc<float>(m.nfft);
  auto cplx = detail::FftwAlloc<float>(m.nfft + 2);
  m.forward = fftwf_plan_dft_r2c_1d(m.nfft, real.get(),
                                    reinterpret_cast<fftwf_complex*>(cplx.get()), FFTW_ESTIMATE);
  m.backward = fftwf_plan_dft_c2r_1d(m.nfft, reinterpret_cast<fftwf_complex*>(cplx.get()),
                                     real.get(), FFTW_ESTIMATE);
  ETHEAD_CHECK(m.forward && m.backward, "FFTW could not plan FFTs of size ", m.nfft);
}

F0Tracker::~F0Tracker() {
  if (!impl_) return;
  std::lock_guard<std::mutex> lock(detail::FftwPlannerMutex());
  if (impl_->forward) fftwf_destroy_plan(impl_->forward);
  if (impl_->backward) fftwf_destroy_plan(impl_->backward);
}

F0Track F0Tracker::Compute(const std::vector<float>& signal) const {
  return Compute(signal.data(), static_cast<int64_t>(signal.size()));
}

F0Track F0Tracker::Compute(const float* x, int64_t n) const {
  const Impl& m = *impl_;
  const F0Config& c = config_;
  CheckSignal(x, n, "F0 tracker");
  // Candidates per frame, then the path through them (Viterbi, Praat's costs)
  // for F0 and the forward-backward pass over the same lattice for voicing.
  Lattice lattice = FindCandidates(m, c, x, n);
  const std::vector<std::vector<double>> delta = LocalScores(&lattice, c);
  const TransitionCost transition(c, m.sample_rate);
  F0Track out;
  out.f0 = BestPathF0(lattice.cands, delta, transition);
  out.voicing = VoicingProbability(lattice.cands, delta, transition, c.voicing_temperature);
  return out;
}

}  // namespace ethead::audio
