// The generators' and the speech features' speed (`ethead bench`,
// docs/performance.md): frames per second of 25 fps motion for the DDPM
// sampler at batch 1 on one utterance and on a batch, DDIM at 50 and 10 steps
// at batch 1, the features' time per second of audio and the peak GPU
// memory. Random speech features and, without a checkpoint, random weights
// and identity statistics (speed does not depend on them). The samplers are
// the paper's, without inference's border blend.
#ifndef ETHEAD_PIPELINE_BENCHMARK_H_
#define ETHEAD_PIPELINE_BENCHMARK_H_

#include <cstdint>
#include <string>

#include "ethead/core/config.h"
#include "ethead/model/talking_head_model.h"

namespace ethead::pipeline {

struct BenchmarkOptions {
  std::string device = "auto";
  double seconds = 10.0;     // utterance length, [0.1, 3600]
  int64_t utterances = 256;  // the batched run's, [1, 4096]
  // > 0 and below the schedule's steps: time this many DDIM steps (one call
  // per step and generator, as DDPM's) and scale to all (for slow CPUs).
  int64_t ddpm_steps = 0;
  bool bf16 = false;  // bf16 denoisers on CUDA
  bool cuda_graphs = true;
  bool overlap_windows = true;
  void Validate() const;
};

// `checkpoint` "" benchmarks `config` (the paper's sizes by default) with
// random weights; else the checkpoint's model. Returns what `ethead bench`
// prints: device, torch, threads, seconds, bf16, cuda_graphs,
// overlap_windows, features {content, emotion, enhancement,
// seconds_per_audio_second}, ddpm_fps_batch1, ddpm_fps_batched, utterances,
// ddim50_fps_batch1, ddim10_fps_batch1 (ddpm_scaled_from_steps, peak_gpu_mib
// where they apply).
Json BenchmarkInference(const std::string& checkpoint, model::TalkingHeadConfig config,
                        const BenchmarkOptions& options);

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_BENCHMARK_H_
