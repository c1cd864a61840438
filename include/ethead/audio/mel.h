// Short-time Fourier transform and log-Mel spectrogram on FFTW (single
// precision). The numbers follow torchaudio.transforms.MelSpectrogram exactly
// (same framing, padding, window, filterbank and scales) followed by
// log(mel + log_offset), so features computed here and in Python agree.
// One MelSpectrogram holds its FFTW plan, window and filterbank; Compute() is
// const and may be called from several threads at once.
#ifndef ETHEAD_AUDIO_MEL_H_
#define ETHEAD_AUDIO_MEL_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ethead/core/rates.h"

namespace ethead::audio {

// A dense row-major float matrix: rows() x cols(), element (r, c) at
// data[r * cols + c]. The audio algorithms use it instead of tensors so that
// they compile without LibTorch headers.
struct FeatureMatrix {
  int64_t rows = 0, cols = 0;
  std::vector<float> data;
  float operator()(int64_t r, int64_t c) const { return data[r * cols + c]; }
  float& operator()(int64_t r, int64_t c) { return data[r * cols + c]; }
};

// The front end's frame grid: 10 ms at 16 kHz. Mel, F0, voicing and saliency
// share it (FeatureConfig takes F0's hop from mel.hop_length).
inline constexpr int kDefaultHopLength = 160;

// The JSON object `mel` of configs/features.json; names and defaults as
// torchaudio.transforms.MelSpectrogram's arguments.
struct MelConfig {
  int sample_rate = kSpeechRate;
  int n_fft = 512;
  int win_length = 400;  // <= n_fft; the window is centred in the n_fft frame
  int hop_length = kDefaultHopLength;
  std::string window = "hann";       // hann | hamming | blackman | rectangular (periodic)
  bool center = true;                // pad n_fft/2 on both sides: frame t centred at t*hop
  std::string pad_mode = "reflect";  // reflect | constant | replicate | circular
  double power = 2.0;                // |X|^power; 2 = power, 1 = magnitude
  int n_mels = 128;
  double f_min = 0.0;
  std::optional<double> f_max = 8000.0;  // null: sample_rate / 2
  std::string mel_scale = "htk";         // htk | slaney
  std::optional<std::string> norm;       // null | "slaney" (area normalisation)
  double log_offset = 1e-6;

  template <typename V>
  void Fields(V& v) {
    v("sample_rate", sample_rate);
    v("n_fft", n_fft);
    v("win_length", win_length);
    v("hop_length", hop_length);
    v("window", window);
    v("center", center);
    v("pad_mode", pad_mode);
    v("power", power);
    v("n_mels", n_mels);
    v("f_min", f_min);
    v("f_max", f_max);
    v("mel_scale", mel_scale);
    v("norm", norm);
    v("log_offset", log_offset);
  }
  void Validate() const;  // throws ethead::Error naming the field and value
  double FMax() const { return f_max ? *f_max : sample_rate / 2.0; }
};

// Number of STFT frames for `n` samples: 1 + n / hop with center, else
// 1 + (n - n_fft) / hop (0 when n < n_fft).
int64_t NumFrames(const MelConfig& config, int64_t n);

class MelSpectrogram {
 public:
  explicit MelSpectrogram(const MelConfig& config);
  ~MelSpectrogram();
  MelSpectrogram(const MelSpectrogram&) = delete;
  MelSpectrogram& operator=(const MelSpectrogram&) = delete;

  // log(mel + log_offset) of a mono signal (N,) at config.sample_rate:
  // (frames, n_mels). Throws for an empty or non-finite signal and for a
  // signal too short for the padding (reflect needs N > n_fft / 2).
  FeatureMatrix Compute(const std::vector<float>& signal) const;
  FeatureMatrix Compute(const float* signal, int64_t n) const;

  // The filterbank as torchaudio.functional.melscale_fbanks returns it:
  // (n_fft / 2 + 1, n_mels).
  FeatureMatrix FilterBank() const;

  const MelConfig& config() const { return config_; }

 private:
  struct Impl;
  MelConfig config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_MEL_H_
