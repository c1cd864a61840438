// What this build runs on: versions, the BLAS library actually loaded, thread
// count and CUDA devices. Printed by `ethead info` and logged by long runs.
#ifndef ETHEAD_CORE_SYSTEM_INFO_H_
#define ETHEAD_CORE_SYSTEM_INFO_H_

#include <string>
#include <vector>

#include "ethead/core/config.h"

namespace ethead {

struct SystemInfo {
  std::string ethead_version;
  std::string ethead_commit;  // the source tree's commit at build time ("<sha>-dirty", "unknown")
  std::string torch_version;
  std::string cuda_runtime;  // the CUDA runtime the build compiled against, "" for a CPU build
  std::string blas;          // e.g. "OpenBLAS 0.3.21 (...)" or "mkl"
  std::vector<std::string> blas_libraries;  // loaded shared objects that provide BLAS
  int threads = 0;                          // CPU threads (core/device.h CpuThreads)
  bool cuda_build = false;                  // compiled against a CUDA LibTorch
  bool cuda_available = false;
  std::vector<std::string> cuda_devices;  // "NVIDIA H100 80GB HBM3 (sm_90, 79.1 GiB)"

  template <typename V>
  void Fields(V& v) {
    v("ethead_version", ethead_version);
    v("ethead_commit", ethead_commit);
    v("torch_version", torch_version);
    v("cuda_runtime", cuda_runtime);
    v("blas", blas);
    v("blas_libraries", blas_libraries);
    v("threads", threads);
    v("cuda_build", cuda_build);
    v("cuda_available", cuda_available);
    v("cuda_devices", cuda_devices);
  }
};

SystemInfo CollectSystemInfo();

}  // namespace ethead

#endif  // ETHEAD_CORE_SYSTEM_INFO_H_
