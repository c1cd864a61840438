// The sound of a talking-head clip: a sidecar audio file of the same stem
// beside the video (<stem>.wav, or any extension audio/decode.h reads) when
// there is one, else the video's first audio stream (audio::ExtractAudioStream:
// the ffmpeg command-line tool, a temporary WAV removed whatever happens).
// Either way decoded and resampled to mono at `rate` Hz by the audio
// component.
#ifndef ETHEAD_VIDEO_CLIP_AUDIO_H_
#define ETHEAD_VIDEO_CLIP_AUDIO_H_

#include <string>
#include <vector>

#include "ethead/core/rates.h"

namespace ethead::video {

struct ClipAudio {
  std::vector<float> samples;  // (N,) mono at the requested rate, in [-1, 1]
  std::string source;          // the sidecar's path, or "<video> (ffmpeg)"
};

// The sidecar of `video_path` ("" when there is none).
std::string FindSidecarAudio(const std::string& video_path);

// Errors name the video: no sidecar and ffmpeg missing, no audio stream,
// ffmpeg failing (its last message is quoted), an empty or unreadable track.
ClipAudio LoadClipAudio(const std::string& video_path, int rate = kSpeechRate);

}  // namespace ethead::video

#endif  // ETHEAD_VIDEO_CLIP_AUDIO_H_
