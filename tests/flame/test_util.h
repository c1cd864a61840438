// The flame and render tests' spelling of the shared helpers in
// common/test_util.h: commands that return their output and report the exit
// status through a pointer.
#ifndef ETHEAD_TESTS_FLAME_TEST_UTIL_H_
#define ETHEAD_TESTS_FLAME_TEST_UTIL_H_

#include <string>

#include "common/test_util.h"

namespace ethead::testing {

// Runs a command line and returns its stdout; *rc gets the exit status.
inline std::string RunCommand(const std::string& cmd, int* rc) {
  std::string out;
  *rc = RunCommand(cmd, &out);
  return out;
}

// Runs tests/<script> of the source tree with the reference Python.
inline std::string RunPython(const std::string& script, const std::string& args, int* rc) {
  return RunCommand(
      std::string(ETHEAD_PYTHON) + " " + ETHEAD_SOURCE_DIR + "/tests/" + script + " " + args, rc);
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_FLAME_TEST_UTIL_H_
