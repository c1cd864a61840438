// ethead bench: speed of the generators and the speech features, as JSON.
#include <cstdio>
#include <string>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/pipeline/benchmark.h"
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
  pipeline::BenchmarkOptions o;
  o.device = device;
  o.seconds = seconds;
  o.utterances = utterances;
  o.ddpm_steps = ddpm_steps;
  o.bf16 = bf16;
  o.cuda_graphs = !no_graphs;
  o.overlap_windows = !no_overlap;
  const Json out = pipeline::BenchmarkInference(
      checkpoint, checkpoint.empty() ? run_config.Resolve().model : model::TalkingHeadConfig(), o);
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace ethead::tools
