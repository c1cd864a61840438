// Helpers shared by the audio tests: a scratch folder, raw float files for
// talking to the Python references, and running commands.
#ifndef ETHEAD_TESTS_AUDIO_TEST_UTIL_H_
#define ETHEAD_TESTS_AUDIO_TEST_UTIL_H_

#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "common/test_util.h"

namespace ethead::audio::testing {

using ethead::testing::TempDir;

template <typename T>
void WriteRaw(const std::string& path, const std::vector<T>& v) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

template <typename T>
std::vector<T> ReadRaw(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  EXPECT_TRUE(in) << "cannot read " << path;
  const auto size = static_cast<size_t>(in.tellg());
  std::vector<T> v(size / sizeof(T));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), v.size() * sizeof(T));
  return v;
}

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

inline CommandResult RunCommand(const std::string& command) {
  CommandResult r;
  r.exit_code = ethead::testing::RunCommand(command, &r.output);
  return r;
}

// Runs tests/audio/<script> with the reference Python; fails the test on error.
inline void RunPython(const std::string& script, const std::string& args) {
  const std::string cmd =
      std::string(ETHEAD_PYTHON) + " " + ETHEAD_SOURCE_DIR + "/tests/audio/" + script + " " + args;
  const CommandResult r = RunCommand(cmd);
  ASSERT_EQ(r.exit_code, 0) << cmd << "\n" << r.output;
}

inline bool HaveProgram(const std::string& name) {
  return RunCommand("command -v " + name + " >/dev/null").exit_code == 0;
}

}  // namespace ethead::audio::testing

#endif  // ETHEAD_TESTS_AUDIO_TEST_UTIL_H_
