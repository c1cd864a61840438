// ethead info: what this build is and what it runs on.
#include <cstdio>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/system_info.h"

namespace ethead::tools {

int InfoMain(int argc, char** argv) {
  bool json = false;
  ArgParser args("ethead info", "ethead info [--json]",
                 "Prints the ethead and LibTorch versions, the BLAS library in use, the "
                 "thread count and the CUDA devices.");
  args.AddFlag("json", &json, "print one JSON object instead of text");
  if (!args.Parse(argc, argv)) return 0;

  const SystemInfo info = CollectSystemInfo();
  if (json) {
    std::printf("%s\n", ToJson(info).dump(2).c_str());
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
  return 0;
}

}  // namespace ethead::tools
