#include "ethead/audio/mel.h"

#include <algorithm>
#include <cmath>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"
#include "fftw_planner.h"

namespace ethead::audio {
namespace {

double HzToMel(double f, const std::string& scale) {
  if (scale == "htk") return 2595.0 * std::log10(1.0 + f / 700.0);
  const double f_sp = 200.0 / 3, min_log_hz = 1000.0, min_log_mel = min_log_hz / f_sp;
  const double logstep = std::log(6.4) / 27.0;
  return f >= min_log_hz ? min_log_mel + std::log(f / min_log_hz) / logstep : f / f_sp;
}

double MelToHz(double m, const std::string& scale) {
  if (scale == "htk") return 700.0 * (std::pow(10.0, m / 2595.0) - 1.0);
  const double f_sp = 200.0 / 3, min_log_hz = 1000.0, min_log_mel = min_log_hz / f_sp;
  const double logstep = std::log(6.4) / 27.0;
  return m >= min_log_mel ? min_log_hz * std::exp(logstep * (m - min_log_mel)) : f_sp * m;
}

// Periodic windows, as torch.hann_window(N) & co. with periodic=True.
std::vector<double> MakeWindow(const std::string& name, int n) {
  std::vector<double> w(n, 1.0);
  const double two_pi = 2.0 * M_PI;
  for (int i = 0; i < n; ++i) {
    const double x = two_pi * i / n;
    if (name == "hann") {
      w[i] = 0.5 - 0.5 * std::cos(x);
    } else if (name == "hamming") {
      w[i] = 0.54 - 0.46 * std::cos(x);
    } else if (name == "blackman") {
      w[i] = 0.42 - 0.5 * std::cos(x) + 0.08 * std::cos(2.0 * x);
    }
  }
  return w;
}

// Index into the padded signal; `i` may lie up to n_fft/2 outside [0, n).
inline int64_t PadIndex(int64_t i, int64_t n, int mode) {
  if (i >= 0 && i < n) return i;
  switch (mode) {
    case 0:  // reflect (the edge sample is not repeated)
      return i < 0 ? -i : 2 * (n - 1) - i;
    case 2:  // replicate
      return i < 0 ? 0 : n - 1;
    case 3:  // circular
      return ((i % n) + n) % n;
    default:  // constant
      return -1;
  }
}

}  // namespace

void MelConfig::Validate() const {
  auto bad = [](const char* key, const auto& value, const char* expected) {
    ETHEAD_FAIL("mel.", key, " = ", value, ": expected ", expected);
  };
  if (sample_rate <= 0) bad("sample_rate", sample_rate, "a positive rate in Hz");
  if (n_fft < 2) bad("n_fft", n_fft, ">= 2");
  if (win_length < 1 || win_length > n_fft) bad("win_length", win_length, "1 .. n_fft");
  if (hop_length < 1) bad("hop_length", hop_length, ">= 1");
  if (window != "hann" && window != "hamming" && window != "blackman" && window != "rectangular")
    bad("window", window, "hann, hamming, blackman or rectangular");
  if (pad_mode != "reflect" && pad_mode != "constant" && pad_mode != "replicate" &&
      pad_mode != "circular")
    bad("pad_mode", pad_mode, "reflect, constant, replicate or circular");
  if (!(power > 0) || !std::isfinite(power)) bad("power", power, "a positive number");
  if (n_mels < 1) bad("n_mels", n_mels, ">= 1");
  if (!(f_min >= 0)) bad("f_min", f_min, ">= 0");
  if (f_max && !(*f_max > f_min && *f_max <= sample_rate / 2.0))
    bad("f_max", *f_max, "f_min < f_max <= sample_rate / 2, or null");
  if (!f_max && !(f_min < sample_rate / 2.0)) bad("f_min", f_min, "< sample_rate / 2");
  if (mel_scale != "htk" && mel_scale != "slaney") bad("mel_scale", mel_scale, "htk or slaney");
  if (norm && *norm != "slaney") bad("norm", *norm, "null or \"slaney\"");
  if (!(log_offset > 0) || !std::isfinite(log_offset))
    bad("log_offset", log_offset, "a positive number");
}

int64_t NumFrames(const MelConfig& c, int64_t n) {
  if (c.center) return 1 + n / c.hop_length;
  return n < c.n_fft ? 0 : 1 + (n - c.n_fft) / c.hop_length;
}

struct MelSpectrogram::Impl {
  int n_fft = 0, n_freqs = 0, win_offset = 0, win_length = 0, pad_mode = 0;
  std::vector<float> window;  // win_length values, placed at win_offset in the frame
  // Sparse filterbank: mel m covers bins [lo[m], lo[m] + weights[m].size()).
  std::vector<int> lo;
  std::vector<std::vector<float>> weights;
  fftwf_plan plan = nullptr;
};

MelSpectrogram::MelSpectrogram(const MelConfig& config) : config_(config), impl_(new Impl) {
  config_.Validate();
  Impl& m = *impl_;
  m.n_fft = config_.n_fft;
  m.n_freqs = config_.n_fft / 2 + 1;
  m.win_length = config_.win_length;
  m.win_offset = (config_.n_fft - config_.win_length) / 2;
  const std::string& pm = config_.pad_mode;
  m.pad_mode = pm == "reflect" ? 0 : pm == "constant" ? 1 : pm == "replicate" ? 2 : 3;
  const auto w = MakeWindow(config_.window, config_.win_length);
  m.window.assign(w.begin(), w.end());

  // Triangular filters between Mel-spaced points, as melscale_fbanks builds them.
  const int n_mels = config_.n_mels;
  const double m_min = HzToMel(config_.f_min, config_.mel_scale);
  const double m_max = HzToMel(config_.FMax(), config_.mel_scale);
  std::vector<double> f_pts(n_mels + 2);
  for (int i = 0; i < n_mels + 2; ++i)
    f_pts[i] = MelToHz(m_min + (m_max - m_min) * i / (n_mels + 1), config_.mel_scale);
  const double nyquist = config_.sample_rate / 2;  // integer division, as torchaudio
  m.lo.assign(n_mels, 0);
  m.weights.assign(n_mels, {});
  for (int j = 0; j < n_mels; ++j) {
    const double enorm = config_.norm ? 2.0 / (f_pts[j + 2] - f_pts[j]) : 1.0;
    int first = -1;
    std::vector<float> row;
    for (int k = 0; k < m.n_freqs; ++k) {
      const double f = m.n_freqs > 1 ? nyquist * k / (m.n_freqs - 1) : 0.0;
      const double down = (f - f_pts[j]) / (f_pts[j + 1] - f_pts[j]);
      const double up = (f_pts[j + 2] - f) / (f_pts[j + 2] - f_pts[j + 1]);
      const double v = std::max(0.0, std::min(down, up)) * enorm;
      if (v > 0) {
        if (first < 0) first = k;
        row.resize(k - first + 1, 0.0f);
        row[k - first] = static_cast<float>(v);
      }
    }
    m.lo[j] = std::max(first, 0);
    m.weights[j] = std::move(row);
  }

  std::lock_guard<std::mutex> lock(detail::FftwPlannerMutex());
  auto in = detail::FftwAlloc<float>(m.n_fft);
  auto out = detail::FftwAlloc<float>(2 * m.n_freqs);
  m.plan = fftwf_plan_dft_r2c_1d(m.n_fft, in.get(), reinterpret_cast<fftwf_complex*>(out.get()),
                                 FFTW_ESTIMATE | FFTW_DESTROY_INPUT);
  ETHEAD_CHECK(m.plan, "FFTW could not plan a real FFT of size ", m.n_fft);
}

MelSpectrogram::~MelSpectrogram() {
  if (impl_ && impl_->plan) {
    std::lock_guard<std::mutex> lock(detail::FftwPlannerMutex());
    fftwf_destroy_plan(impl_->plan);
  }
}

FeatureMatrix MelSpectrogram::FilterBank() const {
  const Impl& m = *impl_;
  FeatureMatrix fb{m.n_freqs, config_.n_mels, {}};
  fb.data.assign(static_cast<size_t>(m.n_freqs) * config_.n_mels, 0.0f);
  for (int j = 0; j < config_.n_mels; ++j)
    for (size_t k = 0; k < m.weights[j].size(); ++k) fb(m.lo[j] + k, j) = m.weights[j][k];
  return fb;
}

FeatureMatrix MelSpectrogram::Compute(const std::vector<float>& signal) const {
  return Compute(signal.data(), static_cast<int64_t>(signal.size()));
}

FeatureMatrix MelSpectrogram::Compute(const float* x, int64_t n) const {
  const Impl& m = *impl_;
  CheckSignal(x, n, "mel spectrogram");
  const int64_t pad = config_.center ? m.n_fft / 2 : 0;
  if (config_.center && m.pad_mode == 0)
    ETHEAD_CHECK(n > pad, "mel spectrogram: signal too short for reflect padding: needs more than ",
                 pad, " samples, got ", n, " (mel.pad_mode = constant accepts any length)");
  if (config_.center && m.pad_mode == 3)
    ETHEAD_CHECK(n >= pad, "mel spectrogram: circular padding needs at least ", pad,
                 " samples, got ", n);
  const int64_t frames = NumFrames(config_, n);
  ETHEAD_CHECK(frames > 0, "mel spectrogram: a signal of ", n,
               " samples is shorter than n_fft = ", m.n_fft, " (center = false)");

  FeatureMatrix out{frames, config_.n_mels, {}};
  out.data.resize(static_cast<size_t>(frames) * config_.n_mels);
  auto in = detail::FftwAlloc<float>(m.n_fft);
  auto spec = detail::FftwAlloc<float>(2 * m.n_freqs);
  std::vector<float> power(m.n_freqs);
  std::fill(in.get(), in.get() + m.n_fft, 0.0f);
  const float offset = static_cast<float>(config_.log_offset);
  const double p = config_.power;

  for (int64_t t = 0; t < frames; ++t) {
    // The window's first sample sits at this index of the unpadded signal.
    const int64_t start = t * config_.hop_length - pad + m.win_offset;
    float* frame = in.get();
    // FFTW_DESTROY_INPUT: rewrite the zero margins around the window each time.
    std::fill(frame, frame + m.win_offset, 0.0f);
    std::fill(frame + m.win_offset + m.win_length, frame + m.n_fft, 0.0f);
    float* dst = frame + m.win_offset;
    if (start >= 0 && start + m.win_length <= n) {
      const float* src = x + start;
      for (int i = 0; i < m.win_length; ++i) dst[i] = src[i] * m.window[i];
    } else {
      for (int i = 0; i < m.win_length; ++i) {
        const int64_t j = PadIndex(start + i, n, m.pad_mode);
        dst[i] = j < 0 ? 0.0f : x[j] * m.window[i];
      }
    }
    fftwf_execute_dft_r2c(m.plan, frame, reinterpret_cast<fftwf_complex*>(spec.get()));
    const float* s = spec.get();
    if (p == 2.0) {
      for (int k = 0; k < m.n_freqs; ++k)
        power[k] = s[2 * k] * s[2 * k] + s[2 * k + 1] * s[2 * k + 1];
    } else if (p == 1.0) {
      for (int k = 0; k < m.n_freqs; ++k)
        power[k] = std::sqrt(s[2 * k] * s[2 * k] + s[2 * k + 1] * s[2 * k + 1]);
    } else {
      for (int k = 0; k < m.n_freqs; ++k)
        power[k] = static_cast<float>(std::pow(
            std::sqrt(double(s[2 * k]) * s[2 * k] + double(s[2 * k + 1]) * s[2 * k + 1]), p));
    }
    float* row = &out.data[static_cast<size_t>(t) * config_.n_mels];
    for (int j = 0; j < config_.n_mels; ++j) {
      const float* w = m.weights[j].data();
      const float* pw = power.data() + m.lo[j];
      const int len = static_cast<int>(m.weights[j].size());
      float acc = 0.0f;
      for (int k = 0; k < len; ++k) acc += w[k] * pw[k];
      row[j] = acc + offset;
    }
    for (int j = 0; j < config_.n_mels; ++j) row[j] = std::log(row[j]);
  }
  return out;
}

}  // namespace ethead::audio
