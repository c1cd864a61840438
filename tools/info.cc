// ethead info: what this build is and what it runs on.
#include <cstdio>
#include <filesystem>
#include <string>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/core/system_info.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/safetensors.h"
#include "ethead/train/distributed.h"

namespace ethead::tools {
namespace {

// `ethead info --checkpoint`: the checkpoint's step, its files' format
// versions (a newer one is refused by SafeTensorsFile, naming the file) and
// the provenance of the start that wrote it. Only the headers and the JSON
// files are read, not the weights.
int CheckpointInfo(const std::string& path, bool json) {
  const std::string dir = io::ResolveCheckpoint(path);
  const Json state = LoadJsonFile(dir + "/state.json");
  const std::string prov_file = dir + "/provenance.json";
  const Json provenance = std::filesystem::exists(prov_file) ? LoadJsonFile(prov_file) : Json();
  Json j = {{"checkpoint", dir}, {"step", state.value("step", int64_t{-1})}};
  for (const char* file : {"model.safetensors", "optimizer.safetensors"}) {
    const std::string f = dir + "/" + file;
    if (!std::filesystem::exists(f)) continue;
    const io::SafeTensorsFile st(f);
    const auto& meta = st.metadata();
    const auto it = meta.find(io::kFormatVersionKey);
    j["format_version"][file] = it == meta.end() ? "none (written before versions)" : it->second;
  }
  j["provenance"] = provenance;
  if (json) {
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("checkpoint %s (step %lld)\n", dir.c_str(),
              static_cast<long long>(j["step"].get<int64_t>()));
  for (const auto& [file, v] : j["format_version"].items())
    std::printf("format     %s: %s\n", file.c_str(), v.get<std::string>().c_str());
  if (provenance.is_null()) {
    std::printf("provenance none (written before ethead recorded it)\n");
    return 0;
  }
  const Json& p = provenance;
  std::printf("made by    ethead %s (commit %s), libtorch %s%s%s\n",
              p["ethead"].value("version", "?").c_str(), p["ethead"].value("commit", "?").c_str(),
              p.value("libtorch", "?").c_str(),
              p.value("cuda_runtime", "").empty() ? "" : ", CUDA ",
              p.value("cuda_runtime", "").c_str());
  std::printf("run        ethead %s on %s, %lld process(es), host %s, started %s\n",
              p.value("command", "?").c_str(), p.value("device", "?").c_str(),
              static_cast<long long>(p.value("world_size", int64_t{1})),
              p.value("host", "?").c_str(), p.value("started", "?").c_str());
  std::printf("config     sha256 %s\n", p.value("config_sha256", "?").c_str());
  const Json inputs = p.value("inputs", Json::object());
  for (const auto& [name, in] : inputs.items()) {
    if (!in.value("exists", true)) {
      std::printf("input      %s: %s (did not exist)\n", name.c_str(),
                  in.value("path", "?").c_str());
      continue;
    }
    std::printf("input      %s: %s, %lld files, %lld bytes, manifest sha256 %s\n", name.c_str(),
                in.value("path", "?").c_str(),
                static_cast<long long>(in.value("files", int64_t{0})),
                static_cast<long long>(in.value("bytes", int64_t{0})),
                in.value("manifest_sha256", "?").c_str());
  }
  return 0;
}

}  // namespace

int InfoMain(int argc, char** argv) {
  bool json = false;
  std::string checkpoint;
  ArgParser args("ethead info", "ethead info [--checkpoint <run|checkpoint>] [--json]",
                 "Prints the ethead version and commit, the LibTorch (and CUDA) versions, the "
                 "BLAS library in use, the thread count, the CUDA devices and the process groups "
                 "of distributed training. With --checkpoint: that checkpoint's step, its files' "
                 "format versions and its provenance (the code, libraries, device, config digest "
                 "and data manifests of the run that wrote it).");
  args.AddFlag("json", &json, "print one JSON object instead of text");
  args.AddString("checkpoint", &checkpoint, "a run folder (its newest checkpoint) or checkpoint");
  if (!args.Parse(argc, argv)) return 0;
  if (!checkpoint.empty()) return CheckpointInfo(checkpoint, json);

  const SystemInfo info = CollectSystemInfo();
  const std::vector<std::string> backends = train::Distributed::Backends();
  if (json) {
    Json j = ToJson(info);
    j["distributed_backends"] = backends;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("ethead     %s (commit %s)\n", info.ethead_version.c_str(),
              info.ethead_commit.c_str());
  std::printf("libtorch   %s%s%s\n", info.torch_version.c_str(),
              info.cuda_runtime.empty() ? "" : ", CUDA runtime ", info.cuda_runtime.c_str());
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
