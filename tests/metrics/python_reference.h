// Runs tests/metrics/reference.py (numpy + scipy through ETHEAD_PYTHON) on
// named arrays and returns its outputs: the independent reference of the
// metrics tests.
#ifndef ETHEAD_TESTS_METRICS_PYTHON_REFERENCE_H_
#define ETHEAD_TESTS_METRICS_PYTHON_REFERENCE_H_

#include <unistd.h>

#include <cstdlib>
#include <string>

#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::testing {

inline io::TensorMap RunReference(const std::string& mode, const io::TensorMap& inputs) {
  char dir[] = "/tmp/ethead_metrics_ref_XXXXXX";
  ETHEAD_CHECK(mkdtemp(dir) != nullptr, "cannot make a temporary folder");
  const std::string in = std::string(dir) + "/in.npz", out = std::string(dir) + "/out.npz";
  io::WriteNpz(in, inputs, /*compress=*/false);
  const std::string cmd = StrCat(ETHEAD_PYTHON, " ", ETHEAD_SOURCE_DIR,
                                 "/tests/metrics/reference.py ", mode, " ", in, " ", out);
  const int rc = std::system(cmd.c_str());
  ETHEAD_CHECK(rc == 0, "reference failed (", rc, "): ", cmd);
  io::TensorMap result = io::ReadNpz(out);
  std::remove(in.c_str());
  std::remove(out.c_str());
  rmdir(dir);
  return result;
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_METRICS_PYTHON_REFERENCE_H_
