// ethead info: what this build is and what it runs on.
#include <cstdio>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/system_info.h"
#include "ethead/train/distributed.h"

namespace ethead::tools {

int InfoMain(int argc, char** argv) {
  bool json = false;
  ArgParser args("ethead info", "ethead info [--json]",
                 "Prints the ethead and LibTorch versions, the BLAS library in use, the "
                 "thread count, the CUDA devices and the process groups of distributed training.");
  args.AddFlag("json", &json, "print one JSON object instead of text");
  if (!args.Parse(argc, argv)) return 0;

  const SystemInfo info = CollectSystemInfo();
  const std::vector<std::string> backends = train::Distributed::Backends();
  if (json) {
    Json j = ToJson(info);
    j["distributed_backends"] = backends;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("ethead     %s\n", info.ethead_version.c_str());
  std::printf("libtorch   %s\n", info.torch_version.c_str());
  std::printf("blas       %s\n", info.blas.c_str());
  for (const auto& l : info.blas_libraries) std::printf("           %s\n", l.c_str());
  std::printf("threads    %d\n", info.threads);
  std::printf("cuda       %s build, %s\n", info.cuda_build ? "CUDA" : "CPU-only",
              info.cuda_available ? "available" : "not available");
  for (const auto& d : info.cuda_devices) std::printf("           %s\n", d.c_str());
  std::string dist;
  for (const auto& b : backends) dist += (dist.empty() ? "" : ", ") + b;
  std::printf("distributed %s\n", dist.empty() ? "none (no Gloo headers, no NCCL)" : dist.c_str());
  return 0;
}

}  // namespace ethead::tools
