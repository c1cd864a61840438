// Device selection from the user-facing strings auto | cpu | cuda | cuda:N.
#ifndef ETHEAD_CORE_DEVICE_H_
#define ETHEAD_CORE_DEVICE_H_

#include <c10/core/Device.h>

#include <functional>
#include <string>

namespace ethead {

// "auto" picks cuda:0 when a GPU is usable, else cpu. "cuda[:N]" throws when
// CUDA is unavailable or N is out of range; anything else throws, naming it.
c10::Device ParseDevice(const std::string& spec);

// Whether this build and machine can run CUDA, and how many devices it sees.
bool CudaAvailable();

// Sets the CPU threads of the compute: `n` > 0 wins, then OMP_NUM_THREADS,
// then every hardware thread (Debian's LibTorch otherwise starts with one
// thread on some machines). Where the BLAS is OpenBLAS with its own pthread
// pool (Debian's), the n threads go to OpenBLAS and LibTorch's OpenMP team
// gets one: the two pools at n threads each fight for the cores (5x slower
// on 2 cores). Elsewhere LibTorch gets n. Returns n.
int ConfigureThreads(int n = 0);
// The count ConfigureThreads set (LibTorch's own count before any call).
int CpuThreads();

// Keeps large CPU tensor buffers in the heap instead of mapping and unmapping
// them on every allocation (glibc's default for blocks above its dynamic mmap
// threshold): training on the CPU allocates the same large activations every
// step, and the page faults of fresh mappings cost up to 7x the arithmetic
// (docs/talking-head.md). Serves blocks below 1 GiB from the heap and trims
// it only above 1 GiB of free space. No-op outside glibc; idempotent.
void ConfigureAllocator();
int CudaDeviceCount();

// Waits for the device's queued work (CUDA; no-op on the CPU). For timing,
// outside hot loops.
void Synchronize(const c10::Device& device);

// Benchmarks: mean seconds per run of `fn` over `iters` runs, after `warmups`
// runs of `warm` (default: `fn` itself), the device synchronised around the
// timed runs.
double TimeSeconds(const c10::Device& device, const std::function<void()>& fn, int iters = 1,
                   int warmups = 1, const std::function<void()>& warm = {});

// CUDA memory held by tensors at its peak since the last reset, in MiB (the
// caching allocator's figure; 0 on the CPU), and the reset.
double PeakCudaMemoryMiB(const c10::Device& device);
void ResetPeakCudaMemory(const c10::Device& device);

}  // namespace ethead

#endif  // ETHEAD_CORE_DEVICE_H_
