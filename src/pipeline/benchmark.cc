#include "ethead/pipeline/benchmark.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/core/system_info.h"
#include "ethead/io/checkpoint.h"
#include "ethead/model/speech_features.h"

namespace ethead::pipeline {

void BenchmarkOptions::Validate() const {
  ParseDevice(device);
  ETHEAD_CHECK(std::isfinite(seconds) && seconds >= 0.1 && seconds <= 3600, "--seconds ", seconds,
               " is outside [0.1, 3600]");
  ETHEAD_CHECK(utterances >= 1 && utterances <= 4096, "--utterances ", utterances,
               " is outside [1, 4096]");
  ETHEAD_CHECK(ddpm_steps >= 0, "--ddpm-steps ", ddpm_steps, " is negative");
}

Json BenchmarkInference(const std::string& checkpoint, model::TalkingHeadConfig cfg,
                        const BenchmarkOptions& options) {
  options.Validate();
  const c10::Device dev = ParseDevice(options.device);
  const double seconds = options.seconds;
  const bool bf16 = options.bf16;
  std::unique_ptr<model::TalkingHeadModel> model;
  if (!checkpoint.empty()) {
    model = std::make_unique<model::TalkingHeadModel>(
        model::TalkingHeadModel::Load(io::ResolveCheckpoint(checkpoint), dev));
    cfg = model->config();
  }
  Json out = {{"device", dev.str()},
              {"torch", CollectSystemInfo().torch_version},
              {"threads", CpuThreads()},
              {"seconds", seconds},
              {"bf16", bf16},
              {"cuda_graphs", dev.is_cuda() && options.cuda_graphs},
              {"overlap_windows", dev.is_cuda() && options.cuda_graphs && options.overlap_windows}};
  // Speech features (backbones need their weights; parameter-free sources run anywhere).
  {
    const model::SpeechFeaturizer feat(cfg.features, options.device);
    if (!model) cfg.SetFeatureDims(feat.content_dim(), feat.emotion_dim(), feat.enhancement_dim());
    std::vector<float> audio(static_cast<size_t>(seconds * kSpeechRate));
    auto gen = at::detail::createCPUGenerator(1);
    at::Tensor a = at::randn({static_cast<int64_t>(audio.size())}, gen) * 0.1;
    std::copy(a.data_ptr<float>(), a.data_ptr<float>() + a.numel(), audio.begin());
    const double t =
        TimeSeconds(dev, [&] { feat.Compute(audio.data(), static_cast<int64_t>(audio.size())); });
    out["features"] = {{"content", cfg.features.content},
                       {"emotion", cfg.features.emotion},
                       {"enhancement", cfg.features.enhancement},
                       {"seconds_per_audio_second", t / seconds}};
  }
  if (!model) {
    model::MotionStats stats{at::zeros({cfg.face_dim()}),
                             at::ones({cfg.face_dim()}),
                             at::zeros({6}),
                             at::ones({6}),
                             at::zeros({cfg.face.content_dim}),
                             at::ones({cfg.face.content_dim}),
                             at::zeros({cfg.face.emotion_dim}),
                             at::ones({cfg.face.emotion_dim}),
                             at::Tensor(),
                             at::Tensor()};
    model = std::make_unique<model::TalkingHeadModel>(cfg, stats);
    model->To(dev);
  }
  model->generator()->eval();
  c10::InferenceMode guard;
  const int64_t frames = static_cast<int64_t>(std::llround(seconds * kMotionFps));
  auto speech = [&](int64_t b) {
    diffusion::SpeechFeatures sp;
    sp.content = at::randn({b, frames, cfg.face.content_dim}, at::TensorOptions().device(dev));
    sp.emotion = at::randn({b, frames, cfg.face.emotion_dim}, at::TensorOptions().device(dev));
    if (cfg.face.enhancement_dim > 0)
      sp.enhancement =
          at::randn({b, frames, cfg.face.enhancement_dim}, at::TensorOptions().device(dev));
    sp.shape = at::zeros({b, flame::kNumShape}, at::TensorOptions().device(dev));
    return sp;
  };
  auto fps = [&](const diffusion::SamplerConfig& s, int64_t b, double scale) {
    const auto sp = speech(b);
    auto run = [&](diffusion::SamplerConfig sampler) {
      sampler.border_blend = 0;  // the paper's samplers
      diffusion::SampleOptions o;
      o.bf16 = bf16 && dev.is_cuda();
      o.cuda_graphs = options.cuda_graphs;
      o.overlap_windows = options.overlap_windows;
      model->generator()->Sample(sp, sampler, o);
    };
    // The warm-up (allocator, cuBLAS, graph capture at this batch size) needs
    // the shapes, not all the steps.
    diffusion::SamplerConfig warm;
    warm.kind = "ddim";
    warm.sampling_steps = 2;
    const double t = TimeSeconds(
        dev, [&] { run(s); }, /*iters=*/1, /*warmups=*/1, [&] { run(warm); });
    return static_cast<double>(frames * b) / (t * scale);
  };
  diffusion::SamplerConfig ddpm;
  double scale = 1.0;
  const int64_t ddpm_steps = options.ddpm_steps;
  if (ddpm_steps > 0 && ddpm_steps < cfg.schedule.num_timesteps) {
    // DDIM over N steps costs what N DDPM steps cost (one call per step and generator).
    ddpm.kind = "ddim";
    ddpm.sampling_steps = ddpm_steps;
    scale = static_cast<double>(cfg.schedule.num_timesteps) / ddpm_steps;
    out["ddpm_scaled_from_steps"] = ddpm_steps;
  }
  ResetPeakCudaMemory(dev);
  out["ddpm_fps_batch1"] = fps(ddpm, 1, scale);
  out["ddpm_fps_batched"] = fps(ddpm, options.utterances, scale);
  out["utterances"] = options.utterances;
  for (int64_t n : {50, 10}) {
    diffusion::SamplerConfig d;
    d.kind = "ddim";
    d.sampling_steps = n;
    out["ddim" + std::to_string(n) + "_fps_batch1"] = fps(d, 1, 1.0);
  }
  if (dev.is_cuda()) out["peak_gpu_mib"] = PeakCudaMemoryMiB(dev);
  return out;
}

}  // namespace ethead::pipeline
