// Speech in any container or codec. What libsndfile reads (decode.h:
// AudioFileExtensions) is decoded directly; anything else, AAC and M4A (MEAD's
// audio) or the sound of a video (.mp4, .mov, ...), through the ffmpeg
// command-line tool: its first audio stream at its own rate and channels to a
// temporary 32-bit float WAV, removed again whatever happens, then mixed to
// mono and resampled by LoadAudio as any file is. The program rather than the
// libav* libraries, as Whisper and librosa's audioread do: no link-time
// dependency on libraries whose API changes with every major version, every
// codec the installed ffmpeg has, and the same command a user can run to see
// what happened; the price, a process and a temporary file per file, is small
// beside inference.
#ifndef ETHEAD_AUDIO_MEDIA_H_
#define ETHEAD_AUDIO_MEDIA_H_

#include <string>
#include <vector>

#include "ethead/core/rates.h"

namespace ethead::audio {

// The extensions decoded through ffmpeg (lower case, with the dot): .m4a,
// .aac, .mp4, .mov, .mkv, .avi, .webm, .m4v.
const std::vector<std::string>& MediaFileExtensions();
// What the commands take as speech: AudioFileExtensions, then MediaFileExtensions.
const std::vector<std::string>& SpeechFileExtensions();

// The first audio stream of `path` (any extension) decoded by ffmpeg, mono at
// `target_rate`. Errors name the file: ffmpeg not installed, no audio track,
// ffmpeg failing (its messages quoted), an empty or non-finite track.
std::vector<float> ExtractAudioStream(const std::string& path, int target_rate = kSpeechRate);

// ExtractAudioStream for the extensions of MediaFileExtensions, LoadAudio
// (libsndfile, which tells formats by their content) for any other.
std::vector<float> LoadSpeechFile(const std::string& path, int target_rate = kSpeechRate);

}  // namespace ethead::audio

#endif  // ETHEAD_AUDIO_MEDIA_H_
