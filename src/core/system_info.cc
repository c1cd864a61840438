#include "ethead/core/system_info.h"

#include <ATen/Version.h>
#include <dlfcn.h>
#include <link.h>
#include <torch/version.h>

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "ethead/core/device.h"
#include "ethead/core/version.h"
#include "ethead_build_info.h"

#ifdef ETHEAD_WITH_CUDA
#include <ATen/cuda/CUDAContext.h>
#endif

namespace ethead {
namespace {

// Shared objects in this process whose names say they provide BLAS; the
// real path shows which alternative Debian's libblas.so.3 points to.
std::vector<std::string> LoadedBlasLibraries() {
  std::set<std::string> found;
  dl_iterate_phdr(
      [](dl_phdr_info* info, size_t, void* data) {
        std::string name = info->dlpi_name ? info->dlpi_name : "";
        if (name.find("blas") != std::string::npos || name.find("mkl") != std::string::npos) {
          char real[PATH_MAX];
          if (realpath(name.c_str(), real)) name = real;
          static_cast<std::set<std::string>*>(data)->insert(name);
        }
        return 0;
      },
      &found);
  return {found.begin(), found.end()};
}

std::string DescribeBlas(const std::vector<std::string>& libs) {
  // OpenBLAS tells its version and build through openblas_get_config().
  using ConfigFn = char* (*)();
  if (auto fn = reinterpret_cast<ConfigFn>(dlsym(RTLD_DEFAULT, "openblas_get_config")))
    return fn();  // "OpenBLAS 0.3.21 DYNAMIC_ARCH ..."
  for (const auto& l : libs) {
    if (l.find("mkl") != std::string::npos) return "Intel MKL";
    if (l.find("blas/libblas") != std::string::npos)
      return "reference BLAS (slow: install libopenblas-dev)";
  }
  // Statically linked BLAS (PyTorch's wheels embed MKL): ask the build config.
  const std::string config = at::show_config();
  auto pos = config.find("BLAS_INFO=");
  if (pos != std::string::npos) {
    auto end = config.find_first_of(", \n", pos);
    return config.substr(pos + 10, end - pos - 10) + " (from the LibTorch build)";
  }
  return "unknown";
}

}  // namespace

SystemInfo CollectSystemInfo() {
  SystemInfo info;
  info.ethead_version = ETHEAD_VERSION;
  info.ethead_commit = ETHEAD_COMMIT;
  info.torch_version = TORCH_VERSION;
  info.blas_libraries = LoadedBlasLibraries();
  info.blas = DescribeBlas(info.blas_libraries);
  info.threads = CpuThreads();
#ifdef ETHEAD_WITH_CUDA
  info.cuda_build = true;
  info.cuda_runtime = StrCat(CUDART_VERSION / 1000, ".", CUDART_VERSION % 1000 / 10);
#endif
  info.cuda_available = CudaAvailable();
#ifdef ETHEAD_WITH_CUDA
  for (int i = 0; i < CudaDeviceCount(); ++i) {
    const auto* p = at::cuda::getDeviceProperties(i);
    info.cuda_devices.push_back(StrCat("cuda:", i, " ", p->name, " (sm_", p->major, p->minor, ", ",
                                       p->totalGlobalMem / double(1ull << 30), " GiB)"));
  }
#endif
  return info;
}

}  // namespace ethead
