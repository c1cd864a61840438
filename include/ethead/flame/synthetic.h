// A synthetic FLAME model for tests and the demo, since the real one is
// licensed and never shipped. It has exactly the official layout (5023
// vertices, 9976 faces, 5 joints, 300 + 100 blend shapes, 36 pose
// correctives) and is geometrically sane so that a rendered preview reads as
// a head: a head surface open only at the neck rim (like FLAME) with a mouth
// slit whose lips close over an inner mouth pocket, a lower face skinned to
// the jaw joint (a positive x rotation opens the mouth), two eyeballs rigidly
// skinned to the eye joints (which sit at their centres), expression
// directions that move lips, mouth corners and brows, and smooth random
// shape directions. Deterministic for a seed; the seed only changes the
// random parts (shape and expression directions beyond the first ten,
// pose correctives), not the geometry.
#ifndef ETHEAD_FLAME_SYNTHETIC_H_
#define ETHEAD_FLAME_SYNTHETIC_H_

#include <cstdint>
#include <map>
#include <string>

#include "ethead/io/npy.h"

namespace ethead::flame {

struct SyntheticFlame {
  io::TensorMap model;                        // official keys, loadable by FlameModel
  std::map<std::string, at::Tensor> regions;  // lips, eye_region, forehead, nose, ...
};

SyntheticFlame MakeSyntheticFlame(uint64_t seed = 0);

// Writes <dir>/model.npz and <dir>/regions.npz (the folder is made).
void WriteSyntheticFlame(const std::string& dir, uint64_t seed = 0);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_SYNTHETIC_H_
