#include "ethead/video/clip_audio.h"

#include <filesystem>

#include "ethead/audio/decode.h"
#include "ethead/audio/media.h"
#include "ethead/core/error.h"

namespace ethead::video {
namespace fs = std::filesystem;

std::string FindSidecarAudio(const std::string& video_path) {
  for (const auto& ext : audio::AudioFileExtensions()) {
    fs::path p = video_path;
    p.replace_extension(ext);
    std::error_code ec;
    if (fs::is_regular_file(p, ec)) return p.string();
  }
  return "";
}

ClipAudio LoadClipAudio(const std::string& video_path, int rate) {
  ClipAudio out;
  const std::string sidecar = FindSidecarAudio(video_path);
  if (!sidecar.empty()) {
    out.source = sidecar;
    out.samples = WithContext("audio of video '" + video_path + "'",
                              [&] { return audio::LoadAudio(sidecar, rate); });
    return out;
  }
  ETHEAD_CHECK(fs::is_regular_file(video_path), video_path, ": video file does not exist");
  out.source = video_path + " (ffmpeg)";
  out.samples = WithContext("no sidecar audio beside '" + video_path + "'",
                            [&] { return audio::ExtractAudioStream(video_path, rate); });
  return out;
}

}  // namespace ethead::video
