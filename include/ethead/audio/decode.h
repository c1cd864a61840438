// Decoding and resampling: every audio file libsndfile reads (WAV, FLAC,
// OGG/Vorbis, AIFF, ... at any rate, channel count and sample format) becomes
// one mono float32 signal at the rate the front end works at (16 kHz by
// default). Channels are averaged, resampling uses libsoxr's high-quality
// (SOXR_HQ, linear-phase) recipe. The file is read in blocks and streamed
// through the resampler, so only the mono output is ever held in memory.
#ifndef ETHEAD_AUDIO_DECODE_H_
#define ETHEAD_AUDIO_DECODE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "ethead/core/rates.h"

namespace ethead::audio {

// The rate the front end, the speech backbones and the models work at (Hz).
using ethead::kSpeechRate;

// What the file held before conversion.
struct AudioFileInfo {
  int64_t frames = 0;   // samples per channel
  int sample_rate = 0;  // Hz
  int channels = 0;
  std::string format;  // libsndfile's name of the major format, e.g. "WAV (Microsoft)"
};

// Decodes `path` to mono float32 at `target_rate` Hz: (N,) samples, clipped to
// [-1, 1]. Throws ethead::Error naming the file for a missing or unreadable
// file, a format libsndfile does not know, an empty signal and NaN/Inf
// samples. `info` (optional) receives the file's own properties.
std::vector<float> LoadAudio(const std::string& path, int target_rate = kSpeechRate,
                             AudioFileInfo* info = nullptr);

// Resamples a mono signal (N,) from `in_rate` to `out_rate` with libsoxr HQ;
// the result has round(N * out_rate / in_rate) samples. Equal rates copy.
std::vector<float> Resample(const std::vector<float>& signal, double in_rate, double out_rate);

// Throws ethead::Error (naming `origin`) when `signal` is empty or holds a
// NaN/Inf sample; used by every entry point that takes a raw signal.
void CheckSignal(const float* signal, int64_t n, const std::string& origin);

// File extensions (lower case, with the dot) that folder mode treats as audio.
const std::vector<std::string>& AudioFileExtensions();

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_DECODE_H_
