// Shared by the backbone loaders: finding the configuration file that comes
// with a checkpoint, and the small YAML subset of the official emotion2vec
// config.yaml (the weights go in through io/state_dict.h).
#ifndef ETHEAD_SRC_BACKBONES_WEIGHTS_UTIL_H_
#define ETHEAD_SRC_BACKBONES_WEIGHTS_UTIL_H_

#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/io/npy.h"

namespace ethead::backbones::detail {

// The first existing file of `candidates`; throws naming them all when none.
std::string FindConfig(const std::string& weights, const std::vector<std::string>& names);

// Parses the block-mapping subset of YAML used by the official config.yaml:
// nested `key: value` mappings by indentation, scalars (integers, floats incl.
// 1e-05, true/false, null, quoted and plain strings), `#` comments. Flow
// collections and lists are kept as strings. Errors name `origin` and the line.
Json ParseSimpleYaml(const std::string& text, const std::string& origin);

// Reads a config file by extension (.yaml/.yml or JSON).
Json LoadConfigFile(const std::string& path);

// Reads `key` of `j` into `*out` when present, with a type error naming origin.
template <typename T>
void Read(const Json& j, const char* key, T* out, const std::string& origin) {
  auto it = j.find(key);
  if (it == j.end() || it->is_null()) return;
  try {
    if constexpr (std::is_same_v<T, double>) {
      if (it->is_string()) {
        *out = std::stod(it->get<std::string>());
        return;
      }
    }
    *out = it->get<T>();
  } catch (const std::exception& e) {
    ETHEAD_FAIL(origin, ": key '", key, "' has the wrong type (", JsonTypeName(*it), ")");
  }
}

}  // namespace ethead::backbones::detail

#endif  // ETHEAD_SRC_BACKBONES_WEIGHTS_UTIL_H_
