// Helpers shared by the test suites: temporary folders, running the Python
// reference (ETHEAD_PYTHON, Debian's /usr/bin/python3 with numpy/scipy/torch),
// and running the ethead CLI.
#ifndef ETHEAD_TESTS_COMMON_TEST_UTIL_H_
#define ETHEAD_TESTS_COMMON_TEST_UTIL_H_

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace ethead::testing {

// A fresh folder under the system temp dir, removed at scope exit.
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "ethead-test-XXXXXX").string();
    path_ = mkdtemp(tmpl.data()) ? tmpl : "";
    if (path_.empty()) ADD_FAILURE() << "mkdtemp failed";
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }
  std::string Path(const std::string& name) const { return *this / name; }

 private:
  std::string path_;
};

inline std::string SourcePath(const std::string& rel) {
  return std::string(ETHEAD_SOURCE_DIR) + "/" + rel;
}

// Runs a shell command; returns its exit status and fills `output` with
// stdout and stderr together.
inline int RunCommand(const std::string& cmd, std::string* output = nullptr) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::string out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) out.append(buf, n);
  int status = pclose(p);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Runs `python3 tests/<script> args...` with the reference interpreter.
inline int RunPython(const std::string& script, const std::string& args,
                     std::string* output = nullptr) {
  return RunCommand(std::string(ETHEAD_PYTHON) + " " + SourcePath("tests/" + script) + " " + args,
                    output);
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_COMMON_TEST_UTIL_H_
