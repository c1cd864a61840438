#include "ethead/io/checkpoint.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <regex>

#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/safetensors.h"
#include "ethead/io/tensor_checks.h"

namespace ethead::io {

void SaveCheckpoint(const std::string& dir, const Checkpoint& ckpt) {
  AtomicDirectory out(dir);
  SaveSafeTensors(out.Path("model.safetensors"), ckpt.model, {{"format", "pt"}});
  if (!ckpt.optimizer.empty()) SaveSafeTensors(out.Path("optimizer.safetensors"), ckpt.optimizer);
  WriteFileAtomic(out.Path("config.json"), ckpt.config.dump(2) + "\n");
  WriteFileAtomic(out.Path("state.json"), ckpt.state.dump(2) + "\n");
  if (!ckpt.provenance.is_null())
    WriteFileAtomic(out.Path("provenance.json"), ckpt.provenance.dump(2) + "\n");
  out.Commit();
}

Checkpoint LoadCheckpoint(const std::string& dir, bool with_optimizer) {
  return WithContext("checkpoint '" + dir + "'", [&] {
    ETHEAD_CHECK(std::filesystem::is_directory(dir), "no such checkpoint folder");
    Checkpoint c;
    c.model = LoadSafeTensors(dir + "/model.safetensors");
    CheckAllFinite(c.model, "'" + dir + "/model.safetensors'");  // a NaN weight samples NaN
    const std::string opt = dir + "/optimizer.safetensors";
    if (with_optimizer && std::filesystem::exists(opt)) c.optimizer = LoadSafeTensors(opt);
    c.config = LoadJsonFile(dir + "/config.json");
    c.state = LoadJsonFile(dir + "/state.json");
    if (std::filesystem::exists(dir + "/provenance.json"))
      c.provenance = LoadJsonFile(dir + "/provenance.json");
    return c;
  });
}

std::string CheckpointDirName(int64_t step) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "step_%08lld", static_cast<long long>(step));
  return buf;
}

std::vector<std::pair<int64_t, std::string>> ListCheckpoints(const std::string& run) {
  namespace fs = std::filesystem;
  std::vector<std::pair<int64_t, std::string>> out;
  const fs::path dir = fs::path(run) / "checkpoints";
  if (!fs::is_directory(dir)) return out;
  static const std::regex re("step_([0-9]+)");
  for (const auto& e : fs::directory_iterator(dir)) {
    std::smatch m;
    const std::string name = e.path().filename().string();
    if (e.is_directory() && std::regex_match(name, m, re) &&
        fs::exists(e.path() / "model.safetensors"))
      out.emplace_back(std::stoll(m[1]), e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string ResolveCheckpoint(const std::string& path) {
  namespace fs = std::filesystem;
  ETHEAD_CHECK(fs::exists(path), "checkpoint '", path, "' does not exist");
  if (fs::exists(fs::path(path) / "model.safetensors")) return path;
  const auto list = ListCheckpoints(path);
  ETHEAD_CHECK(!list.empty(), "'", path,
               "' is neither a checkpoint folder (model.safetensors) nor a run folder with "
               "checkpoints/step_<N>");
  return list.back().second;
}

}  // namespace ethead::io
