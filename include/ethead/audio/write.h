// Writing audio: mono 16-bit PCM WAV, the format of every clip the synthetic
// corpus makes. Samples are quantised here (round to nearest of x * 32767
// after clipping to [-1, 1]) rather than by libsndfile, and the file carries
// no time stamp, so equal signals give byte-identical files.
#ifndef ETHEAD_AUDIO_WRITE_H_
#define ETHEAD_AUDIO_WRITE_H_

#include <cstdint>
#include <string>
#include <vector>

namespace ethead::audio {

// The 16-bit values WriteWav16 stores for a signal (N,).
std::vector<int16_t> QuantizePcm16(const std::vector<float>& signal);

// Writes signal (N,) at `sample_rate` Hz as a mono PCM-16 WAV, atomically.
// Throws naming the file for an empty or non-finite signal or a failed write.
void WriteWav16(const std::string& path, const std::vector<float>& signal, int sample_rate);

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_WRITE_H_
