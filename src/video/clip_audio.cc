#include "ethead/video/clip_audio.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"

extern char** environ;

namespace ethead::video {
namespace fs = std::filesystem;
namespace {

// A file made by mkstemps in the temporary folder, removed on destruction
// (only that file).
class TempFile {
 public:
  explicit TempFile(const std::string& suffix) {
    std::string pattern =
        (fs::temp_directory_path() / ("ethead-" + std::string("XXXXXX"))).string();
    pattern += suffix;
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    const int fd = mkstemps(buf.data(), static_cast<int>(suffix.size()));
    ETHEAD_CHECK(fd >= 0, "cannot create a temporary file in ", fs::temp_directory_path().string(),
                 ": ", std::strerror(errno));
    close(fd);
    path_ = buf.data();
  }
  ~TempFile() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Runs argv with stdin from /dev/null and stdout + stderr into `log`; returns
// the exit status, -1 when the program could not be started.
int Run(const std::vector<std::string>& args, const std::string& log) {
  std::vector<char*> argv;
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return -1;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return -1;
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The tool's messages as one line (at most 400 characters).
std::string Messages(const std::string& file) {
  std::ifstream in(file);
  std::string line, all;
  while (std::getline(in, line))
    if (!line.empty()) all += (all.empty() ? "" : " | ") + line;
  return all.size() > 400 ? all.substr(0, 400) + "..." : all;
}

}  // namespace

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
  TempFile wav(".wav"), log(".log");
  // The first audio stream at its own rate and channels, as 32-bit float WAV;
  // LoadAudio then mixes to mono and resamples (libsoxr), as for any file.
  const int rc =
      Run({"ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y", "-i", video_path,
           "-map", "0:a:0", "-vn", "-c:a", "pcm_f32le", "-f", "wav", wav.path()},
          log.path());
  ETHEAD_CHECK(rc != -1, video_path,
               ": no sidecar audio beside it and the ffmpeg command cannot be run to extract "
               "the sound (Debian: apt-get install ffmpeg)");
  if (rc != 0) {
    const std::string msg = Messages(log.path());
    ETHEAD_CHECK(msg.find("matches no streams") == std::string::npos, video_path,
                 ": no audio track (and no sidecar .wav beside it)");
    ETHEAD_FAIL(video_path, ": ffmpeg could not extract the audio (exit ", rc, "): ", msg);
  }
  out.source = video_path + " (ffmpeg)";
  out.samples = WithContext("audio extracted from video '" + video_path + "'",
                            [&] { return audio::LoadAudio(wav.path(), rate); });
  return out;
}

}  // namespace ethead::video
