#include "ethead/latent/config.h"

#include <cmath>

#include "ethead/core/error.h"

namespace ethead::latent {

void LatentConfig::Validate() const {
  ETHEAD_CHECK(window >= 1, "window: must be >= 1, got ", window);
  ETHEAD_CHECK(jaw_dims == 1 || jaw_dims == 3,
               "jaw_dims: must be 1 (pitch) or 3 (axis-angle), got ", jaw_dims);
  ETHEAD_CHECK(depth >= 1, "depth: must be >= 1, got ", depth);
  ETHEAD_CHECK(heads >= 1, "heads: must be >= 1, got ", heads);
  ETHEAD_CHECK(width >= 1 && width % heads == 0, "width: must be a positive multiple of heads (",
               heads, "), got ", width);
  ETHEAD_CHECK(std::isfinite(mlp_ratio) && mlp_ratio > 0, "mlp_ratio: must be > 0, got ",
               mlp_ratio);
  ETHEAD_CHECK(std::isfinite(temperature) && temperature > 0, "temperature: must be > 0, got ",
               temperature);
  ETHEAD_CHECK(!speech_dim || *speech_dim >= 1, "speech_dim: must be >= 1 or null, got ",
               speech_dim ? *speech_dim : 0);
  ETHEAD_CHECK(std::isfinite(std_floor) && std_floor >= 0 && std_floor < 1,
               "std_floor: must be in [0, 1), got ", std_floor);
}

}  // namespace ethead::latent
