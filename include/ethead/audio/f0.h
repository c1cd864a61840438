// Fundamental frequency (F0) tracking with Boersma's (1993) autocorrelation
// method, the algorithm behind Praat's "To Pitch (ac)": per frame, the
// autocorrelation of a Hann-windowed stretch of 3 periods of the pitch floor is
// divided by the window's own autocorrelation, its peaks (refined by windowed
// sinc interpolation) become voiced candidates beside one unvoiced candidate,
// and a Viterbi search with octave, octave-jump and voicing-transition costs
// picks the path. Frames sit on the Mel frame grid: frame t is centred on
// sample t * hop_length (the Mel spectrogram's center=true convention), so
// F0Tracker and MelSpectrogram with the same hop give the same frame count.
#ifndef ETHEAD_AUDIO_F0_H_
#define ETHEAD_AUDIO_F0_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "ethead/audio/mel.h"

namespace ethead::audio {

// The JSON object `f0` of configs/features.json. The costs and thresholds are
// Praat's defaults for "To Pitch (ac)".
struct F0Config {
  double min_hz = 60.0;   // pitch floor; also sets the window (periods_per_window / min_hz)
  double max_hz = 600.0;  // pitch ceiling
  // Samples between frames. Not a JSON key: inside FeatureConfig it is
  // mel.hop_length (one frame grid); standalone trackers set it here.
  int hop_length = kDefaultHopLength;
  double periods_per_window = 3.0;
  int max_candidates = 15;          // per frame, the unvoiced candidate included
  double silence_threshold = 0.03;  // of the global peak: quieter frames lean unvoiced
  double voicing_threshold = 0.45;  // autocorrelation strength needed to call voiced
  double octave_cost = 0.01;        // per octave below max_hz: favours high candidates
  double octave_jump_cost = 0.35;   // per octave of F0 change between frames
  double voiced_unvoiced_cost = 0.14;
  // Temperature of the forward-backward pass over the same lattice that turns
  // path scores into the voicing probability; smaller is sharper.
  double voicing_temperature = 0.1;

  template <typename V>
  void Fields(V& v) {
    v("min_hz", min_hz);
    v("max_hz", max_hz);
    v("periods_per_window", periods_per_window);
    v("max_candidates", max_candidates);
    v("silence_threshold", silence_threshold);
    v("voicing_threshold", voicing_threshold);
    v("octave_cost", octave_cost);
    v("octave_jump_cost", octave_jump_cost);
    v("voiced_unvoiced_cost", voiced_unvoiced_cost);
    v("voicing_temperature", voicing_temperature);
  }
  void Validate() const;  // throws ethead::Error naming the field and value
};

struct F0Track {
  std::vector<float> f0;       // (frames,) Hz, 0 where unvoiced
  std::vector<float> voicing;  // (frames,) posterior probability of being voiced, [0, 1]
};

class F0Tracker {
 public:
  // `sample_rate` is the rate of the signals given to Compute().
  F0Tracker(const F0Config& config, int sample_rate);
  ~F0Tracker();
  F0Tracker(const F0Tracker&) = delete;
  F0Tracker& operator=(const F0Tracker&) = delete;

  // F0 of a mono signal (N,): 1 + N / hop_length frames. Thread-safe.
  F0Track Compute(const std::vector<float>& signal) const;
  F0Track Compute(const float* signal, int64_t n) const;

  const F0Config& config() const { return config_; }

 private:
  struct Impl;
  F0Config config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_F0_H_
