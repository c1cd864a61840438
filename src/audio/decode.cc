#include "ethead/audio/decode.h"

#include <sndfile.h>
#include <soxr.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::audio {
namespace {

// Samples (all channels) per block read from the file; bounds the interleaved buffer.
constexpr sf_count_t kBlockFrames = 1 << 16;

struct SndfileCloser {
  void operator()(SNDFILE* f) const { sf_close(f); }
};
struct SoxrDeleter {
  void operator()(soxr* s) const { soxr_delete(s); }
};

std::string FormatName(int format) {
  SF_FORMAT_INFO fi;
  std::memset(&fi, 0, sizeof(fi));
  fi.format = format & SF_FORMAT_TYPEMASK;
  if (sf_command(nullptr, SFC_GET_FORMAT_INFO, &fi, sizeof(fi)) == 0 && fi.name) return fi.name;
  return StrCat("format 0x", std::hex, format);
}

// Streams mono blocks through libsoxr into `out`.
class StreamResampler {
 public:
  StreamResampler(double in_rate, double out_rate, std::vector<float>* out)
      : ratio_(out_rate / in_rate), out_(out) {
    soxr_error_t err = nullptr;
    soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
    soxr_quality_spec_t q = soxr_quality_spec(SOXR_HQ, 0);
    soxr_runtime_spec_t rt = soxr_runtime_spec(1);
    soxr_.reset(soxr_create(in_rate, out_rate, 1, &err, &io, &q, &rt));
    ETHEAD_CHECK(soxr_ && !err, "libsoxr cannot resample ", in_rate, " Hz to ", out_rate,
                 " Hz: ", err ? err : "unknown error");
  }

  void Push(const float* in, size_t n) { Run(in, n); }
  // Flushes the resampler's tail; `total_in` input samples were pushed.
  void Finish(int64_t total_in) {
    Run(nullptr, 0);
    const auto expected = static_cast<size_t>(std::llround(total_in * ratio_));
    out_->resize(expected, 0.0f);  // soxr's flush may end a sample early or late
  }

 private:
  void Run(const float* in, size_t n) {
    size_t consumed = 0;
    // An empty input (nullptr) asks soxr to drain; keep calling until it stops.
    while (true) {
      const size_t room = static_cast<size_t>(std::ceil((n - consumed) * ratio_)) + 4096;
      const size_t old = out_->size();
      out_->resize(old + room);
      size_t idone = 0, odone = 0;
      soxr_error_t err = soxr_process(soxr_.get(), in ? in + consumed : nullptr, n - consumed,
                                      &idone, out_->data() + old, room, &odone);
      ETHEAD_CHECK(!err, "libsoxr failed: ", err);
      out_->resize(old + odone);
      consumed += idone;
      if (in ? consumed >= n : odone == 0) break;
    }
  }

  double ratio_;
  std::vector<float>* out_;
  std::unique_ptr<soxr, SoxrDeleter> soxr_;
};

std::vector<float> Load(const std::string& path, int target_rate, AudioFileInfo* info) {
  ETHEAD_CHECK(target_rate > 0, "target sample rate must be positive, got ", target_rate);
  io::CheckInputFile(path);  // a FIFO or device would block or never end
  {
    FILE* probe = std::fopen(path.c_str(), "rb");
    ETHEAD_CHECK(probe, "cannot open audio file: ", std::strerror(errno));
    std::fclose(probe);
  }
  SF_INFO sfinfo;
  std::memset(&sfinfo, 0, sizeof(sfinfo));
  std::unique_ptr<SNDFILE, SndfileCloser> file(sf_open(path.c_str(), SFM_READ, &sfinfo));
  ETHEAD_CHECK(file, "unsupported or unreadable audio format (libsndfile: ", sf_strerror(nullptr),
               ")");
  ETHEAD_CHECK(sfinfo.channels > 0 && sfinfo.samplerate > 0, "invalid header: ", sfinfo.channels,
               " channels at ", sfinfo.samplerate, " Hz");
  // Real recordings lie far inside these; a header outside them is corrupt.
  ETHEAD_CHECK(sfinfo.samplerate >= 1000 && sfinfo.samplerate <= 768000,
               "the header's sample rate ", sfinfo.samplerate,
               " Hz is outside [1000, 768000] Hz (corrupt header?)");
  ETHEAD_CHECK(sfinfo.channels <= 64, "the header declares ", sfinfo.channels,
               " channels, more than 64 (corrupt header?)");
  ETHEAD_CHECK(sfinfo.frames != 0, "empty audio: the file holds no samples");
  if (info) {
    info->frames = sfinfo.frames;
    info->sample_rate = sfinfo.samplerate;
    info->channels = sfinfo.channels;
    info->format = FormatName(sfinfo.format);
  }
  // Integer formats arrive scaled to [-1, 1); float formats pass through.
  sf_command(file.get(), SFC_SET_NORM_FLOAT, nullptr, SF_TRUE);

  const int channels = sfinfo.channels;
  const bool resample = sfinfo.samplerate != target_rate;
  std::vector<float> out;
  if (sfinfo.frames > 0 && sfinfo.frames != SF_COUNT_MAX) {
    // The header's frame count is a claim: reserve no more than the file
    // could hold at one byte a frame (a file that holds more, as FLAC
    // silence can, only grows the vector), so that a few bytes announcing
    // 2^40 frames do not allocate terabytes.
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(path, ec);
    const double frames = std::min(double(sfinfo.frames), ec ? 0.0 : double(bytes));
    out.reserve(static_cast<size_t>(std::ceil(frames * target_rate / sfinfo.samplerate)) + 16);
  }
  std::unique_ptr<StreamResampler> resampler;
  if (resample) resampler = std::make_unique<StreamResampler>(sfinfo.samplerate, target_rate, &out);

  // A block holds kBlockFrames samples of all channels together (up to 1024
  // channels: a header must not make us allocate 256 MB for a small file).
  const sf_count_t block_frames = std::max<sf_count_t>(1, kBlockFrames / channels);
  std::vector<float> block(static_cast<size_t>(block_frames) * channels);
  std::vector<float> mono(static_cast<size_t>(block_frames));
  int64_t total = 0;
  while (true) {
    const sf_count_t got = sf_readf_float(file.get(), block.data(), block_frames);
    if (got <= 0) break;
    const float scale = 1.0f / channels;
    for (sf_count_t i = 0; i < got; ++i) {
      const float* frame = &block[static_cast<size_t>(i) * channels];
      float s = 0.0f;
      for (int c = 0; c < channels; ++c) s += frame[c];
      s = channels == 1 ? s : s * scale;
      if (!std::isfinite(s)) {
        ETHEAD_FAIL("non-finite sample (", s, ") at frame ", total + i, " (",
                    double(total + i) / sfinfo.samplerate, " s)");
      }
      mono[static_cast<size_t>(i)] = s;
    }
    if (resampler) {
      resampler->Push(mono.data(), static_cast<size_t>(got));
    } else {
      out.insert(out.end(), mono.begin(), mono.begin() + got);
    }
    total += got;
  }
  if (sf_error(file.get()) != SF_ERR_NO_ERROR) {
    ETHEAD_FAIL("decoding failed after ", total, " frames (libsndfile: ", sf_strerror(file.get()),
                ")");
  }
  ETHEAD_CHECK(total > 0, "empty audio: no samples could be decoded");
  if (sfinfo.frames != SF_COUNT_MAX && total < sfinfo.frames) {
    // libsndfile stops quietly at a cut-off FLAC or WAV. MPEG headers only
    // estimate the length, so there a shortfall is not evidence of damage.
    if ((sfinfo.format & SF_FORMAT_TYPEMASK) == SF_FORMAT_MPEG) {
      spdlog::warn("{} of {} announced frames decoded", total, sfinfo.frames);
    } else {
      ETHEAD_FAIL("truncated or corrupt file: the header announces ", sfinfo.frames,
                  " frames, only ", total, " could be decoded");
    }
  }
  if (resampler) resampler->Finish(total);
  // Far above the target rate, a short file holds less than one output sample.
  ETHEAD_CHECK(!out.empty(), "empty audio: ", total, " frames at ", sfinfo.samplerate,
               " Hz give no sample at ", target_rate, " Hz");
  // Resampling may overshoot full scale slightly, float files may exceed it.
  for (float& s : out) s = std::clamp(s, -1.0f, 1.0f);
  return out;
}

}  // namespace

std::vector<float> LoadAudio(const std::string& path, int target_rate, AudioFileInfo* info) {
  return WithContext("reading audio file '" + path + "'",
                     [&] { return Load(path, target_rate, info); });
}

std::vector<float> Resample(const std::vector<float>& signal, double in_rate, double out_rate) {
  ETHEAD_CHECK(in_rate > 0 && out_rate > 0, "resample: rates must be positive, got ", in_rate,
               " and ", out_rate);
  if (in_rate == out_rate) return signal;
  std::vector<float> out;
  out.reserve(static_cast<size_t>(std::ceil(signal.size() * out_rate / in_rate)) + 16);
  StreamResampler r(in_rate, out_rate, &out);
  r.Push(signal.data(), signal.size());
  r.Finish(static_cast<int64_t>(signal.size()));
  return out;
}

void CheckSignal(const float* signal, int64_t n, const std::string& origin) {
  ETHEAD_CHECK(n > 0, origin, ": empty signal (0 samples)");
  for (int64_t i = 0; i < n; ++i) {
    ETHEAD_CHECK(std::isfinite(signal[i]), origin, ": non-finite sample (", signal[i],
                 ") at index ", i);
  }
}

const std::vector<std::string>& AudioFileExtensions() {
  static const std::vector<std::string> kExt = {".wav", ".flac", ".ogg", ".oga",  ".opus",
                                                ".mp3", ".aiff", ".aif", ".aifc", ".au",
                                                ".snd", ".caf",  ".w64", ".rf64"};
  return kExt;
}

}  // namespace ethead::audio
