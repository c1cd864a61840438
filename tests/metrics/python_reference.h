// Runs tests/metrics/reference.py (numpy + scipy through ETHEAD_PYTHON) on
// named arrays and returns its outputs: the independent reference of the
// metrics tests.
#ifndef ETHEAD_TESTS_METRICS_PYTHON_REFERENCE_H_
#define ETHEAD_TESTS_METRICS_PYTHON_REFERENCE_H_

#include <string>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::testing {

// Throws (naming the command, with its output) when the reference fails.
inline io::TensorMap RunReference(const std::string& mode, const io::TensorMap& inputs) {
  TempDir dir;
  io::WriteNpz(dir / "in.npz", inputs, /*compress=*/false);
  const CommandResult r =
      RunPython("metrics/reference.py", mode + " " + (dir / "in.npz") + " " + (dir / "out.npz"));
  ETHEAD_CHECK(r.ok(), "reference failed (", r.exit_code, "): ", r.command, "\n", r.output);
  return io::ReadNpz(dir / "out.npz");
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_METRICS_PYTHON_REFERENCE_H_
