// Seeding. One seed makes a run repeatable: LibTorch's CPU and CUDA
// generators, and the std::mt19937_64 engines components derive from it.
#ifndef ETHEAD_CORE_RANDOM_H_
#define ETHEAD_CORE_RANDOM_H_

#include <cstdint>
#include <random>

namespace ethead {

// Seeds LibTorch's default CPU generator and every CUDA generator.
void SeedEverything(uint64_t seed);

// A reproducible engine for stream `stream` of `seed` (SplitMix64 of both),
// so that independent parts draw independent numbers from one user seed.
std::mt19937_64 MakeEngine(uint64_t seed, uint64_t stream = 0);

}  // namespace ethead

#endif  // ETHEAD_CORE_RANDOM_H_
