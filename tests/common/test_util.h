// The helpers every test suite shares (the ethead_test_util library, linked
// by ethead_add_test): scratch folders, paths into the source tree, running
// commands and the Python references (ETHEAD_PYTHON, Debian's /usr/bin/python3
// with numpy/scipy/torch), raw float files, and closeness checks with an
// absolute and a relative tolerance.
#ifndef ETHEAD_TESTS_COMMON_TEST_UTIL_H_
#define ETHEAD_TESTS_COMMON_TEST_UTIL_H_

#include <gtest/gtest.h>
#include <sys/types.h>

#include <cstdint>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "ethead/core/config.h"

namespace at {
class Tensor;
}  // namespace at

namespace ethead::testing {

// A fresh folder under the system temp dir, removed with everything in it at
// scope exit.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string operator/(const std::string& name) const { return path_ + "/" + name; }
  std::string Path(const std::string& name) const { return *this / name; }

 private:
  std::string path_;
};

// <source tree>/<rel>.
std::string SourcePath(const std::string& rel);

// What a command did.
struct CommandResult {
  std::string command;  // the command line that ran
  int exit_code = -1;   // its exit status; -1 when it did not exit normally or could not start
  std::string output;   // its stdout and stderr together
  bool ok() const { return exit_code == 0; }
};

// Runs a shell command line and waits for it.
CommandResult RunCommand(const std::string& command);

// Runs `ETHEAD_PYTHON <source>/tests/<script> <args>`, e.g.
// RunPython("nn/nn_reference.py", in + " " + out).
CommandResult RunPython(const std::string& script, const std::string& args = "");

// For ASSERT_TRUE / EXPECT_TRUE: success when the command exited with 0; the
// failure message holds the command, its exit status and its output.
::testing::AssertionResult Succeeded(const CommandResult& result);

// The arguments joined by spaces into one command line (none holds a space).
std::string JoinArgs(const std::vector<std::string>& args);

// Runs `args` as `world` processes of one data-parallel run, as torchrun
// starts them (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR=127.0.0.1, a free
// MASTER_PORT, OMP_NUM_THREADS=1), and waits for all; ok when every one exited
// with 0 (the output holds every rank's).
CommandResult RunRanks(const std::vector<std::string>& args, int world);

// Starts argv[0] with `args` (no shell), its output to /dev/null, and returns
// its pid without waiting: for tests that kill a run part-way.
pid_t SpawnQuiet(const std::vector<std::string>& args);

// Starts `args` as SpawnQuiet does and kills it with SIGKILL as soon as
// `ready()` holds (polled every 5 ms), then reaps it. Fails when the process
// ends by itself first, or when `ready` does not hold within `seconds`: the
// kill -9 half of the resume tests.
::testing::AssertionResult KillWhen(const std::vector<std::string>& args,
                                    const std::function<bool()>& ready, double seconds);

// The records of a run's log.jsonl whose "type" is `type`, in order.
std::vector<Json> LogRecords(const std::string& log_jsonl, const std::string& type);

// The last line of a command's output that starts with '{', parsed: the JSON
// summary a command prints after its log lines.
Json LastJsonLine(const std::string& output);

// The mean of records[from..to)[key] (or [key][sub]).
double MeanOf(const std::vector<Json>& records, size_t from, size_t to, const std::string& key,
              const std::string& sub = "");

// Whether `name` is a program on PATH.
bool HaveProgram(const std::string& name);

// Raw native-endian arrays, the format the audio tests exchange with their
// Python references (np.fromfile / ndarray.tofile).
template <typename T>
void WriteRaw(const std::string& path, const std::vector<T>& v) {
  std::ofstream out(path, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()),
            static_cast<std::streamsize>(v.size() * sizeof(T)));
  EXPECT_TRUE(out.good()) << "cannot write " << path;
}

template <typename T>
std::vector<T> ReadRaw(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  EXPECT_TRUE(in) << "cannot read " << path;
  if (!in) return {};
  const auto size = static_cast<size_t>(in.tellg());
  std::vector<T> v(size / sizeof(T));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * sizeof(T)));
  return v;
}

// Closeness of `actual` to `expected`, element by element, as torch.allclose
// (equal_nan=False) has it:
//   |actual - expected| <= atol + rtol * |expected|
// Equal infinities are close; a NaN on either side never is. The shapes must
// be equal (no broadcasting). The message (on success too) gives the largest
// absolute error, the largest relative error |a - e| / |e| (over elements with
// e != 0) and the worst element, the one furthest outside (or least inside)
// its bound, with its index, both values and the count of elements outside.
// Tensors are compared in float64 on the CPU, whatever their dtype and device.
::testing::AssertionResult AllClose(const at::Tensor& actual, const at::Tensor& expected,
                                    double atol, double rtol);
::testing::AssertionResult AllClose(const std::vector<double>& actual,
                                    const std::vector<double>& expected, double atol, double rtol);
::testing::AssertionResult AllClose(const std::vector<float>& actual,
                                    const std::vector<double>& expected, double atol, double rtol);
::testing::AssertionResult AllClose(const std::vector<float>& actual,
                                    const std::vector<float>& expected, double atol, double rtol);

// The same on flat arrays of `shape` (its product is the length of both).
::testing::AssertionResult AllCloseFlat(const std::vector<double>& actual,
                                        const std::vector<double>& expected,
                                        const std::vector<int64_t>& shape, double atol,
                                        double rtol);

}  // namespace ethead::testing

// EXPECT_ALLCLOSE(actual, expected, atol, rtol) << "what": a non-fatal
// failure at the caller's line when AllClose fails; ASSERT_ALLCLOSE returns.
#define EXPECT_ALLCLOSE(actual, expected, atol, rtol) \
  EXPECT_TRUE(::ethead::testing::AllClose((actual), (expected), (atol), (rtol)))
#define ASSERT_ALLCLOSE(actual, expected, atol, rtol) \
  ASSERT_TRUE(::ethead::testing::AllClose((actual), (expected), (atol), (rtol)))

#endif  // ETHEAD_TESTS_COMMON_TEST_UTIL_H_
