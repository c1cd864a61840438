#include "ethead/io/checkpoint.h"

#include <filesystem>

#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/safetensors.h"

namespace ethead::io {

void SaveCheckpoint(const std::string& dir, const Checkpoint& ckpt) {
  AtomicDirectory out(dir);
  SaveSafeTensors(out.Path("model.safetensors"), ckpt.model, {{"format", "pt"}});
  if (!ckpt.optimizer.empty()) SaveSafeTensors(out.Path("optimizer.safetensors"), ckpt.optimizer);
  WriteFileAtomic(out.Path("config.json"), ckpt.config.dump(2) + "\n");
  WriteFileAtomic(out.Path("state.json"), ckpt.state.dump(2) + "\n");
  out.Commit();
}

Checkpoint LoadCheckpoint(const std::string& dir, bool with_optimizer) {
  return WithContext("checkpoint '" + dir + "'", [&] {
    ETHEAD_CHECK(std::filesystem::is_directory(dir), "no such checkpoint folder");
    Checkpoint c;
    c.model = LoadSafeTensors(dir + "/model.safetensors");
    const std::string opt = dir + "/optimizer.safetensors";
    if (with_optimizer && std::filesystem::exists(opt)) c.optimizer = LoadSafeTensors(opt);
    c.config = LoadJsonFile(dir + "/config.json");
    c.state = LoadJsonFile(dir + "/state.json");
    return c;
  });
}

}  // namespace ethead::io
