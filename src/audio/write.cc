#include "ethead/audio/write.h"

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"

namespace ethead::audio {

std::vector<int16_t> QuantizePcm16(const std::vector<float>& signal) {
  std::vector<int16_t> out(signal.size());
  for (size_t i = 0; i < signal.size(); ++i) {
    const double x = std::clamp(static_cast<double>(signal[i]), -1.0, 1.0);
    out[i] = static_cast<int16_t>(std::lround(x * 32767.0));
  }
  return out;
}

void WriteWav16(const std::string& path, const std::vector<float>& signal, int sample_rate) {
  CheckSignal(signal.data(), static_cast<int64_t>(signal.size()), path);
  ETHEAD_CHECK(sample_rate > 0, path, ": sample rate must be positive, got ", sample_rate);
  const std::vector<int16_t> pcm = QuantizePcm16(signal);
  io::WriteAtomicWith(path, [&](const std::string& tmp) {
    SF_INFO info;
    std::memset(&info, 0, sizeof(info));
    info.samplerate = sample_rate;
    info.channels = 1;
    info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
    SNDFILE* f = sf_open(tmp.c_str(), SFM_WRITE, &info);
    ETHEAD_CHECK(f, path, ": cannot open for writing: ", sf_strerror(nullptr));
    const sf_count_t n = static_cast<sf_count_t>(pcm.size());
    const sf_count_t wrote = sf_write_short(f, pcm.data(), n);
    const std::string err = wrote == n ? "" : sf_strerror(f);
    sf_close(f);
    ETHEAD_CHECK(wrote == n, path, ": wrote ", wrote, " of ", n, " samples: ", err);
  });
}

}  // namespace ethead::audio
