// The flags `ethead infer` and `ethead stream` share, bound to the one
// options core (pipeline::InferenceOptions): device, sampler, seed,
// execution; and the stream's own.
#ifndef ETHEAD_TOOLS_INFERENCE_FLAGS_H_
#define ETHEAD_TOOLS_INFERENCE_FLAGS_H_

#include <string>

#include "ethead/core/config_args.h"
#include "ethead/pipeline/talking_head.h"

namespace ethead::tools {

inline void AddSamplerFlags(ConfigArgs<pipeline::InferenceOptions>& cfg,
                            const std::string& seed_help) {
  cfg.Option("device", "device", "auto | cpu | cuda[:N]");
  cfg.Option("sampler", "sampler.kind", "ddpm (all steps) | ddim");
  cfg.Option("steps", "sampler.sampling_steps", "DDIM sampling steps; 0: all");
  cfg.Option("eta", "sampler.eta", "DDIM stochasticity: 0 deterministic, 1 DDPM-like");
  cfg.Option("border-blend", "sampler.border_blend",
             "blend each window's first N frames onto the frames it continues (0: off, the "
             "paper's sampler)");
  cfg.Option("seed", "seed", "noise seed (" + seed_help + ")");
  cfg.Flag("bf16", "execution.bf16", true, "run the denoisers in bfloat16 on CUDA");
  cfg.Flag("no-cuda-graphs", "execution.cuda_graphs", false,
           "run the denoiser eagerly on CUDA (no graphs)");
  cfg.Flag("host-noise", "execution.host_noise", true,
           "draw the noise on the CPU: a seed gives the same noise on every device");
}

inline void AddStreamFlags(ConfigArgs<pipeline::InferenceOptions>& cfg) {
  cfg.Option("context-ms", "stream.context_ms",
             "audio before a window its features see (default 5000)");
  cfg.Option("lookahead-ms", "stream.lookahead_ms",
             "audio past a window's end waited for before it is generated (default 0)");
  cfg.Flag("no-warmup", "stream.warmup", false,
           "on CUDA, capture the graphs during the first windows instead of before");
}

}  // namespace ethead::tools

#endif  // ETHEAD_TOOLS_INFERENCE_FLAGS_H_
