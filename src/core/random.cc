#include "ethead/core/random.h"

#include <torch/utils.h>

namespace ethead {

void SeedEverything(uint64_t seed) { torch::manual_seed(seed); }

std::mt19937_64 MakeEngine(uint64_t seed, uint64_t stream) {
  auto splitmix = [](uint64_t x) {
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
  };
  return std::mt19937_64(splitmix(splitmix(seed) ^ (stream * 0xD1B54A32D192ED03ull)));
}

}  // namespace ethead
