// Named vertex regions of the FLAME mesh (the index lists of the official
// FLAME_masks.pkl: lips, eye_region, forehead, nose, face, ...), which the
// metrics (LVE over the lips, EVE over eye_region + forehead, FDD over the
// upper face) and the preview use. Stored as an .npz of 1-D integer arrays.
#ifndef ETHEAD_FLAME_REGIONS_H_
#define ETHEAD_FLAME_REGIONS_H_

#include <ATen/core/Tensor.h>

#include <map>
#include <string>
#include <vector>

namespace ethead::flame {

class FlameRegions {
 public:
  FlameRegions() = default;
  // name -> 1-D int64 vertex indices; throws when an index is outside
  // [0, num_vertices) or an array is not a 1-D integer list; `origin` names
  // the source in errors.
  FlameRegions(std::map<std::string, at::Tensor> regions, const std::string& origin,
               int64_t num_vertices = 5023);

  static FlameRegions Load(const std::string& path, int64_t num_vertices = 5023);
  void Save(const std::string& path) const;

  bool Has(const std::string& name) const { return regions_.count(name) > 0; }
  // (N,) int64 indices; throws naming the region and the ones available.
  const at::Tensor& Get(const std::string& name) const;
  // Sorted union of several regions (e.g. {"eye_region", "forehead"} for EVE).
  at::Tensor Union(const std::vector<std::string>& names) const;
  std::vector<std::string> Names() const;

 private:
  std::map<std::string, at::Tensor> regions_;
};

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_REGIONS_H_
