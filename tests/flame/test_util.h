// Helpers shared by the flame and render tests: a scratch folder and running
// the Python references through ETHEAD_PYTHON.
#ifndef ETHEAD_TESTS_FLAME_TEST_UTIL_H_
#define ETHEAD_TESTS_FLAME_TEST_UTIL_H_

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

namespace ethead::testing {

// A fresh folder under the system temp dir, removed at destruction.
class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/ethead-test-XXXXXX";
    path_ = ::mkdtemp(tmpl);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string Path(const std::string& name) const { return path_ + "/" + name; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

// Runs a command line and returns its stdout; *rc gets the exit status.
inline std::string RunCommand(const std::string& cmd, int* rc) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) {
    *rc = -1;
    return out;
  }
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = ::pclose(p);
  *rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return out;
}

// Runs tests/<script> of the source tree with the reference Python.
inline std::string RunPython(const std::string& script, const std::string& args, int* rc) {
  return RunCommand(
      std::string(ETHEAD_PYTHON) + " " + ETHEAD_SOURCE_DIR + "/tests/" + script + " " + args, rc);
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_FLAME_TEST_UTIL_H_
