#include "ethead/io/state_dict.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include "ethead/core/error.h"

namespace ethead::io {
namespace {

std::string Shape(at::IntArrayRef s) {
  std::string out = "(";
  for (size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + ")";
}

// At most 40 names, then how many more.
std::string Join(const std::vector<std::string>& items) {
  constexpr size_t kMax = 40;
  std::string out;
  for (size_t i = 0; i < items.size() && i < kMax; ++i) out += (i ? ", " : "") + items[i];
  if (items.size() > kMax) out += ", ... (" + std::to_string(items.size() - kMax) + " more)";
  return out;
}

}  // namespace

TensorMap StateOf(const NamedTensors& targets, bool cpu) {
  TensorMap m;
  for (const auto& [name, t] : targets) m[name] = cpu ? t.detach().cpu() : t.detach();
  return m;
}

NamedTensors Targets(const TensorMap& live) { return NamedTensors(live.begin(), live.end()); }

void LoadState(const NamedTensors& targets, const TensorMap& state, const std::string& origin,
               const StateLoad& how) {
  std::vector<std::string> missing, mismatched, unexpected;
  std::set<std::string> used;
  for (const auto& [name, target] : targets) {
    const std::string key = how.prefix + name;
    auto it = state.find(key);
    if (it == state.end()) {
      missing.push_back(key);
      continue;
    }
    used.insert(key);
    if (it->second.sizes() != target.sizes())
      mismatched.push_back(key + ": file " + Shape(it->second.sizes()) + ", model " +
                           Shape(target.sizes()));
  }
  if (how.strict)
    for (const auto& [key, t] : state)
      if (key.rfind(how.prefix, 0) == 0 && !used.count(key) &&
          !(how.ignorable && how.ignorable(key)))
        unexpected.push_back(key);
  if (!missing.empty() || !mismatched.empty() || !unexpected.empty()) {
    std::string msg = origin + ": the tensors do not match the model";
    if (!missing.empty())
      msg += "\n  " + std::to_string(missing.size()) + " missing: " + Join(missing);
    if (!unexpected.empty())
      msg += "\n  " + std::to_string(unexpected.size()) + " unexpected: " + Join(unexpected);
    if (!mismatched.empty())
      msg += "\n  " + std::to_string(mismatched.size()) + " shape mismatches: " + Join(mismatched);
    ETHEAD_FAIL(msg);
  }
  c10::NoGradGuard no_grad;
  for (const auto& [name, target] : targets) {
    const at::Tensor& src = state.at(how.prefix + name);
    ETHEAD_CHECK(src.is_floating_point() || !target.is_floating_point(), origin, ": tensor '",
                 how.prefix + name, "' is not floating point");
    const_cast<at::Tensor&>(target).copy_(src);
  }
}

}  // namespace ethead::io
