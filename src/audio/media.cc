#include "ethead/audio/media.h"

#include <fcntl.h>
#include <spawn.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "ethead/audio/decode.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"

extern char** environ;

namespace ethead::audio {
namespace fs = std::filesystem;
namespace {

// A temporary folder removed, with what is in it, on destruction.
class TempFolder {
 public:
  TempFolder() {
    std::string pattern = (fs::temp_directory_path() / "ethead-audio-XXXXXX").string();
    ETHEAD_CHECK(mkdtemp(pattern.data()) != nullptr, "cannot create a temporary folder in '",
                 fs::temp_directory_path().string(), "': ", std::strerror(errno));
    path_ = pattern;
  }
  ~TempFolder() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Runs `argv` with standard input from /dev/null and standard output and
// error into `log`; the exit status, or -1 when the program cannot start.
int Run(const std::vector<std::string>& argv, const std::string& log) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return -1;
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// The program's messages as one line, at most 400 characters.
std::string Messages(const std::string& log) {
  std::ifstream in(log);
  std::string line, all;
  while (std::getline(in, line))
    if (!line.empty()) all += (all.empty() ? "" : " | ") + line;
  return all.size() > 400 ? all.substr(0, 400) + "..." : all;
}

bool Has(const std::vector<std::string>& list, const std::string& ext) {
  return std::find(list.begin(), list.end(), ext) != list.end();
}

}  // namespace

const std::vector<std::string>& MediaFileExtensions() {
  static const std::vector<std::string> kExt = {".m4a", ".aac", ".mp4",  ".mov",
                                                ".mkv", ".avi", ".webm", ".m4v"};
  return kExt;
}

const std::vector<std::string>& SpeechFileExtensions() {
  static const std::vector<std::string> kExt = [] {
    std::vector<std::string> e = AudioFileExtensions();
    for (const std::string& m : MediaFileExtensions()) e.push_back(m);
    return e;
  }();
  return kExt;
}

std::vector<float> ExtractAudioStream(const std::string& path, int target_rate) {
  ETHEAD_CHECK(fs::is_regular_file(path), "audio file '", path, "' does not exist");
  TempFolder tmp;
  const std::string wav = tmp.path() + "/audio.wav", log = tmp.path() + "/ffmpeg.log";
  const int rc = Run({"ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-i", path,
                      "-map", "0:a:0", "-vn", "-c:a", "pcm_f32le", "-f", "wav", wav},
                     log);
  ETHEAD_CHECK(rc != -1, "'", path,
               "': decoding it needs the ffmpeg command-line tool, which cannot be run "
               "(Debian: apt-get install ffmpeg)");
  if (rc != 0) {
    const std::string msg = Messages(log);
    ETHEAD_CHECK(msg.find("matches no streams") == std::string::npos, "'", path,
                 "' has no audio track");
    ETHEAD_FAIL("'", path, "': ffmpeg could not decode its audio (exit status ", rc, "): ", msg);
  }
  return WithContext("the audio track of '" + path + "'",
                     [&] { return LoadAudio(wav, target_rate); });
}

std::vector<float> LoadSpeechFile(const std::string& path, int target_rate) {
  if (Has(MediaFileExtensions(), io::LowerExtension(path)))
    return ExtractAudioStream(path, target_rate);
  return LoadAudio(path, target_rate);
}

}  // namespace ethead::audio
