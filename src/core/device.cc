#include "ethead/core/device.h"

#include <ATen/Parallel.h>
#include <torch/cuda.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <thread>

#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "ethead/core/error.h"
#ifdef ETHEAD_WITH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#include <c10/cuda/CUDAFunctions.h>
#endif

namespace ethead {

bool CudaAvailable() { return torch::cuda::is_available(); }

int CudaDeviceCount() {
  return CudaAvailable() ? static_cast<int>(torch::cuda::device_count()) : 0;
}

int ConfigureThreads(int n) {
  if (n <= 0) {
    const char* env = std::getenv("OMP_NUM_THREADS");
    n = env && std::atoi(env) > 0 ? std::atoi(env)
                                  : static_cast<int>(std::thread::hardware_concurrency());
  }
  if (n > 0 && at::get_num_threads() != n) at::set_num_threads(n);
  return at::get_num_threads();
}

void ConfigureAllocator() {
#ifdef __GLIBC__
  // One arena: the autograd engine's and the intra-op threads' large blocks
  // then come from the growable main heap too (other arenas' heaps are capped
  // at 64 MiB, so their large blocks are always fresh mappings).
  mallopt(M_ARENA_MAX, 1);
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  mallopt(M_TOP_PAD, 256 << 20);
#endif
}

void Synchronize(const c10::Device& device) {
#ifdef ETHEAD_WITH_CUDA
  if (device.is_cuda()) c10::cuda::device_synchronize();
#else
  (void)device;
#endif
}

double TimeSeconds(const c10::Device& device, const std::function<void()>& fn, int iters,
                   int warmups, const std::function<void()>& warm) {
  for (int i = 0; i < warmups; ++i) (warm ? warm : fn)();
  Synchronize(device);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < iters; ++i) fn();
  Synchronize(device);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
         std::max(iters, 1);
}

double PeakCudaMemoryMiB(const c10::Device& device) {
#ifdef ETHEAD_WITH_CUDA
  if (device.is_cuda()) {
    const auto stats =
        c10::cuda::CUDACachingAllocator::getDeviceStats(device.has_index() ? device.index() : 0);
    // Entry 0 of every stat array is the aggregate over pool types.
    return static_cast<double>(stats.allocated_bytes[0].peak) / (1024.0 * 1024.0);
  }
#else
  (void)device;
#endif
  return 0.0;
}

void ResetPeakCudaMemory(const c10::Device& device) {
#ifdef ETHEAD_WITH_CUDA
  if (device.is_cuda())
    c10::cuda::CUDACachingAllocator::resetPeakStats(device.has_index() ? device.index() : 0);
#else
  (void)device;
#endif
}

c10::Device ParseDevice(const std::string& spec) {
  if (spec == "auto") return CudaAvailable() ? c10::Device(c10::kCUDA, 0) : c10::Device(c10::kCPU);
  if (spec == "cpu") return c10::Device(c10::kCPU);
  if (spec.rfind("cuda", 0) == 0) {
    int index = 0;
    if (spec.size() > 4) {
      const std::string num = spec.substr(5);
      bool digits = spec[4] == ':' && !num.empty() && num.size() < 4;
      for (char c : num) digits = digits && std::isdigit(static_cast<unsigned char>(c));
      ETHEAD_CHECK(digits, "device '", spec, "': expected auto, cpu, cuda or cuda:N");
      index = std::stoi(num);
    }
    ETHEAD_CHECK(CudaAvailable(), "device '", spec,
                 "': CUDA is not available (this build or machine has no usable GPU)");
    ETHEAD_CHECK(index < CudaDeviceCount(), "device '", spec, "': only ", CudaDeviceCount(),
                 " CUDA device(s) visible");
    return c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(index));
  }
  ETHEAD_FAIL("device '", spec, "': expected auto, cpu, cuda or cuda:N");
}

}  // namespace ethead
