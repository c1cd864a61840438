// The benchmarks' profiler: runs a piece of work under PyTorch's Kineto
// profiler (CPU and, on a GPU, CUDA activity) and saves a Chrome trace that
// bench/trace_summary.py reads. Header-only: the benchmarks are single files.
#ifndef ETHEAD_BENCH_KINETO_PROFILE_H_
#define ETHEAD_BENCH_KINETO_PROFILE_H_

#include <torch/csrc/autograd/profiler_kineto.h>

#include <cstdio>
#include <functional>
#include <set>
#include <string>

#include "ethead/core/device.h"
#include "ethead/core/error.h"

namespace ethead::bench {

// Runs `fn` under the Kineto profiler and saves the Chrome trace to `path`;
// `what` names the work in the message (e.g. "two steps").
inline void Profile(const c10::Device& dev, const std::function<void()>& fn,
                    const std::string& path, const std::string& what) {
  namespace prof = torch::profiler::impl;
  const prof::ProfilerConfig config(prof::ProfilerState::KINETO);
  std::set<prof::ActivityType> activities{prof::ActivityType::CPU};
  if (dev.is_cuda()) activities.insert(prof::ActivityType::CUDA);
  try {
    torch::autograd::profiler::prepareProfiler(config, activities);
    torch::autograd::profiler::enableProfiler(config, activities);
    fn();
    Synchronize(dev);
    torch::autograd::profiler::disableProfiler()->save(path);
  } catch (const c10::Error& e) {  // e.g. a LibTorch built without Kineto (Debian's)
    throw Error(std::string("--profile ") + path + ": " + e.what_without_backtrace());
  }
  std::fprintf(stderr, "profile of %s written to %s\n", what.c_str(), path.c_str());
}

}  // namespace ethead::bench

#endif  // ETHEAD_BENCH_KINETO_PROFILE_H_
