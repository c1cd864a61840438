// tracking::ReadTrackerFile (`ethead import`: SMIRK / EMOCA / FLAME fits) on any
// bytes as a tracker .npz; the first byte picks the format (mod 3) and
// whether a video frame rate of 30 fps is given (bit 2). An accepted file is
// then converted (ConvertTracking, with silent audio of the file's duration
// when it is at most 20 s): the conversion may refuse it with an
// ethead::Error, and what it returns must be finite, at 25 fps, with
// round(duration x 25) frames. Errors of the reader must name the file.
#include <ATen/ATen.h>

#include <cmath>

#include "ethead/tracking/tracker_import.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

namespace {

void CheckFinite(const at::Tensor& t, const char* name) {
  ethead::fuzz::TouchTensor(t, name);
  if (!at::isfinite(t).all().item<bool>())
    ethead::fuzz::Finding(std::string("non-finite value in converted ") + name);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  if (size < 1) return 0;
  static const std::string path = fuzz::TempPath("fit.npz");
  fuzz::WriteFile(path, data + 1, size - 1);
  const tracking::TrackerFormat format = static_cast<tracking::TrackerFormat>(data[0] % 3);
  const double video_fps = (data[0] & 4) ? 30.0 : 0.0;
  tracking::TrackedFrames frames;
  if (!fuzz::ExpectError(path,
                         [&] { frames = tracking::ReadTrackerFile(path, format, video_fps); }))
    return 0;
  const int64_t n = frames.frames();
  if (frames.rotation.sizes() != at::IntArrayRef{n, 3} ||
      frames.jaw.sizes() != at::IntArrayRef{n, 3} || frames.exp.sizes() != at::IntArrayRef{n, 50} ||
      frames.shape.dim() != 2 || frames.shape.size(0) != n || frames.shape.size(1) < 100 ||
      frames.valid.sizes() != at::IntArrayRef{n})
    fuzz::Finding("accepted tracker file with inconsistent shapes");
  if (!(frames.fps > 0) || !std::isfinite(frames.fps)) fuzz::Finding("accepted a bad fps");
  const double seconds = n / frames.fps;
  if (seconds > 20.0) return 0;
  const std::vector<float> audio(static_cast<size_t>(std::llround(seconds * 16000)), 0.f);
  tracking::ImportConfig config;
  fuzz::ExpectError("", [&] {
    tracking::ConversionReport report;
    for (const tracking::ConvertedClip& c :
         tracking::ConvertTracking(frames, audio, config, &report)) {
      const int64_t t = c.seq.frames();
      if (std::llabs(static_cast<long long>(t) - std::llround(c.audio.size() / 16000.0 * 25.0)) > 0)
        fuzz::Finding("converted clip whose frames are not round(duration x 25)");
      CheckFinite(c.seq.exp, "exp");
      CheckFinite(c.seq.jaw, "jaw");
      CheckFinite(c.seq.neck, "neck");
      CheckFinite(c.seq.shape, "shape");
    }
  });
  return 0;
}
