#include "ethead/train/provenance.h"

#include <unistd.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <map>

#include "ethead/core/error.h"
#include "ethead/core/sha256.h"
#include "ethead/core/system_info.h"

namespace ethead::train {
namespace fs = std::filesystem;

Json DataManifest(const std::string& path) {
  std::error_code ec;
  ETHEAD_CHECK(fs::exists(path, ec), "input '", path, "' does not exist");
  std::vector<std::pair<std::string, uintmax_t>> files;
  if (fs::is_directory(path, ec)) {
    for (fs::recursive_directory_iterator
             it(path, fs::directory_options::follow_directory_symlink, ec),
         end;
         !ec && it != end; it.increment(ec)) {
      std::error_code fe;
      if (!it->is_regular_file(fe)) continue;
      files.emplace_back(it->path().lexically_relative(path).generic_string(), it->file_size(fe));
    }
    ETHEAD_CHECK(!ec, "listing input '", path, "': ", ec.message());
  } else {
    files.emplace_back(fs::path(path).filename().string(), fs::file_size(path, ec));
  }
  std::sort(files.begin(), files.end());
  std::string lines;
  uintmax_t bytes = 0;
  for (const auto& [name, size] : files) {
    lines += name + "\t" + std::to_string(size) + "\n";
    bytes += size;
  }
  return {{"path", fs::absolute(path).lexically_normal().string()},
          {"files", files.size()},
          {"bytes", bytes},
          {"manifest_sha256", Sha256(lines)}};
}

Json MakeProvenance(const std::string& command, const Json& config, c10::Device device,
                    int64_t world, const std::vector<std::pair<std::string, std::string>>& inputs) {
  const SystemInfo sys = CollectSystemInfo();
  char host[256] = "";
  gethostname(host, sizeof(host) - 1);
  char started[32];
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::strftime(started, sizeof(started), "%Y-%m-%dT%H:%M:%SZ", &utc);
  Json in = Json::object();
  std::map<std::string, Json> listed;  // one listing per folder (--val is often --data)
  for (const auto& [name, path] : inputs) {
    std::error_code ec;
    if (path.empty()) continue;
    const std::string key = fs::absolute(path).lexically_normal().string();
    Json& manifest = listed[key];
    if (manifest.is_null())  // not listed yet; a path that does not exist is a cache to come
      manifest = fs::exists(path, ec) ? DataManifest(path) : Json{{"path", key}, {"exists", false}};
    in[name] = manifest;
  }
  return {{"command", command},
          {"ethead", {{"version", sys.ethead_version}, {"commit", sys.ethead_commit}}},
          {"libtorch", sys.torch_version},
          {"cuda_runtime", sys.cuda_runtime},
          {"device", device.str()},
          {"world_size", world},
          {"host", host},
          {"started", started},
          {"config_sha256", Sha256(config.dump(2) + "\n")},
          {"inputs", in}};
}

}  // namespace ethead::train
