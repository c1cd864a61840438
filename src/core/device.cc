#include "ethead/core/device.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>
#include <torch/cuda.h>

#include <algorithm>
#include <atomic>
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

namespace {
// OpenBLAS built with pthreads (Debian's default libblas.so.3) keeps a thread
// pool of its own beside LibTorch's OpenMP team. With both at n threads on n
// cores each spins while the other works: the paper-size denoiser ran 5x
// slower at 2 threads than at 1 on the 2-core CI machine (perf: a third of
// the time in libgomp's spin, a fifth in OpenBLAS's sched_yield).
using OpenBlasParallelFn = int (*)();
using OpenBlasSetThreadsFn = void (*)(int);
OpenBlasSetThreadsFn OpenBlasOwnThreadPool() {
  auto parallel =
      reinterpret_cast<OpenBlasParallelFn>(dlsym(RTLD_DEFAULT, "openblas_get_parallel"));
  if (!parallel || parallel() != 1) return nullptr;  // 0: sequential, 1: pthreads, 2: OpenMP
  return reinterpret_cast<OpenBlasSetThreadsFn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
}
std::atomic<int> configured_threads{0};
}  // namespace

int CpuThreads() {
  const int n = configured_threads.load();
  return n > 0 ? n : at::get_num_threads();
}

int ConfigureThreads(int n) {
  if (n <= 0) {
    const char* env = std::getenv("OMP_NUM_THREADS");
    n = env && std::atoi(env) > 0 ? std::atoi(env)
                                  : static_cast<int>(std::thread::hardware_concurrency());
  }
  if (n <= 0) return at::get_num_threads();
  if (const auto set_blas_threads = OpenBlasOwnThreadPool()) {
    // The matrix products (most of the time) get the n threads; the other
    // operators run on one.
    set_blas_threads(n);
    if (at::get_num_threads() != 1) at::set_num_threads(1);
  } else if (at::get_num_threads() != n) {
    at::set_num_threads(n);
  }
  configured_threads = n;
  return n;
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
