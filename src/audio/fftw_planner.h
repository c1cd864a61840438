// FFTW's planner (fftwf_plan_*, fftwf_destroy_plan) is not thread-safe: every
// call in the process must hold this one mutex. Executing a finished plan on
// new arrays (fftwf_execute_dft_r2c & co.) is thread-safe and needs no lock.
// Plans use FFTW_ESTIMATE: on the sizes used here it ran as fast as
// FFTW_MEASURE (docs/audio.md), costs milliseconds instead of about a second
// per process, and picks the same algorithm every time, so results are
// reproducible bit for bit across processes.
#ifndef ETHEAD_SRC_AUDIO_FFTW_PLANNER_H_
#define ETHEAD_SRC_AUDIO_FFTW_PLANNER_H_

#include <fftw3.h>

#include <cstddef>
#include <memory>
#include <mutex>

namespace ethead::audio::detail {

inline std::mutex& FftwPlannerMutex() {
  static std::mutex mu;
  return mu;
}

// fftwf_malloc'd buffers keep the SIMD alignment the plans were made with.
struct FftwFree {
  void operator()(void* p) const { fftwf_free(p); }
};
template <typename T>
using FftwBuffer = std::unique_ptr<T[], FftwFree>;
template <typename T>
FftwBuffer<T> FftwAlloc(size_t n) {
  return FftwBuffer<T>(static_cast<T*>(fftwf_malloc(sizeof(T) * n)));
}

}  // namespace ethead::audio::detail

#endif  // ETHEAD_SRC_AUDIO_FFTW_PLANNER_H_
