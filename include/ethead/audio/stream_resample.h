// Resampling a signal that arrives in chunks (`ethead stream --rate`): libsoxr
// HQ, as audio::Resample, fed block by block. The output lags the input by the
// filter's delay (a few ms at HQ) until Finish() drains it; in all it has
// round(N · out_rate / in_rate) samples for N pushed.
#ifndef ETHEAD_AUDIO_STREAM_RESAMPLE_H_
#define ETHEAD_AUDIO_STREAM_RESAMPLE_H_

#include <cstdint>
#include <memory>
#include <vector>

namespace ethead::audio {

class StreamingResampler {
 public:
  // Rates in Hz, each in [1000, 768000]; throws ethead::Error otherwise.
  StreamingResampler(double in_rate, double out_rate);
  ~StreamingResampler();
  StreamingResampler(const StreamingResampler&) = delete;
  StreamingResampler& operator=(const StreamingResampler&) = delete;

  // n input samples (mono); returns the output samples ready now.
  std::vector<float> Push(const float* in, int64_t n);
  // Drains the filter: the rest of the output (the total then has
  // round(N · out_rate / in_rate) samples). Push after Finish throws.
  std::vector<float> Finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_STREAM_RESAMPLE_H_
