#include "ethead/flame/regions.h"

#include <ATen/ATen.h>

#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::flame {

FlameRegions::FlameRegions(std::map<std::string, at::Tensor> regions, const std::string& origin,
                           int64_t num_vertices) {
  ETHEAD_CHECK(!regions.empty(), origin, ": no vertex regions");
  for (auto& [name, t] : regions) {
    ETHEAD_CHECK(t.dim() == 1, origin, ": region '", name,
                 "' must be a 1-D list of vertex indices, got shape ", t.sizes());
    ETHEAD_CHECK(!at::isFloatingType(t.scalar_type()) && t.scalar_type() != at::kBool, origin,
                 ": region '", name, "' must hold integer vertex indices, got ", t.scalar_type());
    ETHEAD_CHECK(t.numel() > 0, origin, ": region '", name, "' is empty");
    at::Tensor idx = t.to(at::kLong).contiguous();
    const int64_t lo = idx.min().item<int64_t>(), hi = idx.max().item<int64_t>();
    ETHEAD_CHECK(lo >= 0 && hi < num_vertices, origin, ": region '", name,
                 "' has vertex indices in [", lo, ", ", hi, "], outside [0, ", num_vertices, ")");
    regions_[name] = idx;
  }
}

FlameRegions FlameRegions::Load(const std::string& path, int64_t num_vertices) {
  return WithContext("loading FLAME regions '" + path + "'", [&] {
    io::TensorMap m = io::ReadNpz(path);
    return FlameRegions(std::map<std::string, at::Tensor>(m.begin(), m.end()), path, num_vertices);
  });
}

void FlameRegions::Save(const std::string& path) const {
  io::WriteNpz(path, io::TensorMap(regions_.begin(), regions_.end()));
}

const at::Tensor& FlameRegions::Get(const std::string& name) const {
  auto it = regions_.find(name);
  if (it == regions_.end()) {
    std::string names;
    for (const auto& [n, _] : regions_) names += (names.empty() ? "" : ", ") + n;
    ETHEAD_FAIL("no vertex region '", name, "' (have: ", names, ")");
  }
  return it->second;
}

at::Tensor FlameRegions::Union(const std::vector<std::string>& names) const {
  std::vector<at::Tensor> parts;
  for (const auto& n : names) parts.push_back(Get(n));
  ETHEAD_CHECK(!parts.empty(), "FlameRegions::Union: no region names given");
  return std::get<0>(at::_unique(at::cat(parts), /*sorted=*/true));
}

std::vector<std::string> FlameRegions::Names() const {
  std::vector<std::string> out;
  for (const auto& [n, _] : regions_) out.push_back(n);
  return out;
}

}  // namespace ethead::flame
