// ethead bench: speed of the generators and the speech features, as JSON.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/rates.h"
#include "ethead/core/system_info.h"
#include "ethead/io/checkpoint.h"
#include "ethead/model/speech_features.h"
#include "ethead/train/trainer.h"

namespace ethead::tools {

int BenchMain(int argc, char** argv) {
  std::string checkpoint, device = "auto";
  double seconds = 10.0;
  int64_t utterances = 256, ddpm_steps = 0;
  bool bf16 = false, no_graphs = false, no_overlap = false;
  ArgParser args(
      "ethead bench",
      "bench [--checkpoint <run> | --config <run config>] [--set key=value ...] "
      "[--device auto|cpu|cuda[:N]] [--seconds S] [--utterances N] [--ddpm-steps N] [--bf16] "
      "[--no-cuda-graphs]",
      "Prints, as JSON, the generators' frames per second (25 fps motion) for the DDPM "
      "sampler at batch 1 on one S-second utterance and on a batch of N utterances, DDIM at "
      "50 and 10 steps at batch 1, the speech features' time per second of audio, and the "
      "peak GPU memory. Weights are random unless --checkpoint is given (speed does not "
      "depend on them). --ddpm-steps N < 500 times N steps and scales to 500 (for slow CPUs; "
      "the JSON says so). The samplers are the paper's, without infer's border blend (one "
      "more denoiser call per window).");
  args.AddString("checkpoint", &checkpoint, "a trained run (its config and weights)");
  ConfigArgs<train::RunConfig> run_config(args, "run configuration (default configs: paper sizes)");
  args.AddString("device", &device, "auto (default) | cpu | cuda[:N]");
  args.AddDouble("seconds", &seconds, "utterance length (default 10)");
  args.AddInt("utterances", &utterances, "utterances of the batched run (default 256)");
  args.AddInt("ddpm-steps", &ddpm_steps, "time only this many DDPM steps and scale (default all)");
  args.AddFlag("bf16", &bf16, "run the denoisers in bfloat16 on CUDA");
  args.AddFlag("no-cuda-graphs", &no_graphs, "run the denoiser eagerly on CUDA (no graphs)");
  args.AddFlag("no-overlap", &no_overlap,
               "with graphs, run the face and head windows one after the other");
  if (!args.Parse(argc, argv)) return 0;
  ETHEAD_CHECK(std::isfinite(seconds) && seconds >= 0.1 && seconds <= 3600, "--seconds ", seconds,
               " is outside [0.1, 3600]");
  ETHEAD_CHECK(utterances >= 1 && utterances <= 4096, "--utterances ", utterances,
               " is outside [1, 4096]");
  ETHEAD_CHECK(ddpm_steps >= 0, "--ddpm-steps ", ddpm_steps, " is negative");
  const c10::Device dev = ParseDevice(device);
  model::TalkingHeadConfig cfg;
  std::unique_ptr<model::TalkingHeadModel> model;
  if (!checkpoint.empty()) {
    model = std::make_unique<model::TalkingHeadModel>(
        model::TalkingHeadModel::Load(io::ResolveCheckpoint(checkpoint), dev));
    cfg = model->config();
  } else {
    cfg = run_config.Resolve().model;
  }
  Json out = {{"device", dev.str()},
              {"torch", CollectSystemInfo().torch_version},
              {"threads", CpuThreads()},
              {"seconds", seconds},
              {"bf16", bf16},
              {"cuda_graphs", dev.is_cuda() && !no_graphs},
              {"overlap_windows", dev.is_cuda() && !no_graphs && !no_overlap}};
  // Speech features (backbones need their weights; parameter-free sources run anywhere).
  {
    const model::SpeechFeaturizer feat(cfg.features, device);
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
  const int64_t frames = static_cast<int64_t>(std::llround(seconds * 25));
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
      o.cuda_graphs = !no_graphs;
      o.overlap_windows = !no_overlap;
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
  if (ddpm_steps > 0 && ddpm_steps < cfg.schedule.num_timesteps) {
    // DDIM over N steps costs what N DDPM steps cost (one call per step and generator).
    ddpm.kind = "ddim";
    ddpm.sampling_steps = ddpm_steps;
    scale = static_cast<double>(cfg.schedule.num_timesteps) / ddpm_steps;
    out["ddpm_scaled_from_steps"] = ddpm_steps;
  }
  ResetPeakCudaMemory(dev);
  out["ddpm_fps_batch1"] = fps(ddpm, 1, scale);
  out["ddpm_fps_batched"] = fps(ddpm, utterances, scale);
  out["utterances"] = utterances;
  for (int64_t n : {50, 10}) {
    diffusion::SamplerConfig d;
    d.kind = "ddim";
    d.sampling_steps = n;
    out["ddim" + std::to_string(n) + "_fps_batch1"] = fps(d, 1, 1.0);
  }
  if (dev.is_cuda()) out["peak_gpu_mib"] = PeakCudaMemoryMiB(dev);
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace ethead::tools
