// The one way a module's state goes into and out of a tensor map (a
// checkpoint's or an export's model.safetensors, converted weights): named
// targets (the live parameters and buffers), a key prefix, strict or not,
// and one error wording that names the file and every key that does not fit.
#ifndef ETHEAD_IO_STATE_DICT_H_
#define ETHEAD_IO_STATE_DICT_H_

#include <functional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "ethead/io/npy.h"

namespace ethead::io {

// (name, live tensor) pairs; copying into a tensor writes the module's own.
using NamedTensors = std::vector<std::pair<std::string, at::Tensor>>;

// The parameters and buffers of a torch::nn::Module (any type with
// named_parameters() and named_buffers()), named as they give them after
// `prefix`; buffers named in `skip` (not stored) are left out.
template <typename Module>
NamedTensors ModuleTensors(const Module& module, const std::string& prefix = "",
                           const std::set<std::string>& skip = {}) {
  NamedTensors out;
  for (const auto& p : module.named_parameters()) out.emplace_back(prefix + p.key(), p.value());
  for (const auto& b : module.named_buffers())
    if (!skip.count(b.key())) out.emplace_back(prefix + b.key(), b.value());
  return out;
}

// The same pairs as a map of detached tensors (on the CPU with `cpu`).
TensorMap StateOf(const NamedTensors& targets, bool cpu = false);
NamedTensors Targets(const TensorMap& live);  // a State() map's tensors as targets

struct StateLoad {
  // Keys of the map are prefix + target name.
  std::string prefix;
  // Strict: every key of the map under `prefix` must be a target's (keys for
  // which `ignorable` holds aside). Not strict: other keys may be there (a
  // checkpoint holding several modules).
  bool strict = true;
  std::function<bool(const std::string&)> ignorable;
};

// Copies state[prefix + name] into every target (converting the dtype; an
// integer tensor into a floating target is refused). One ethead::Error names
// `origin` and lists every missing key, every unexpected key (strict) and
// every shape mismatch:
//   <origin>: the tensors do not match the model
//     N missing: a, b
//     N unexpected: c
//     N shape mismatches: d: file (3, 3), model (48, 48)
void LoadState(const NamedTensors& targets, const TensorMap& state, const std::string& origin,
               const StateLoad& how = {});

}  // namespace ethead::io

#endif  // ETHEAD_IO_STATE_DICT_H_
