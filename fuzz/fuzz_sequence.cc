// flame::ReadFlameSequence on any bytes as a <clip>.npz: the sequence files
// that infer, eval, export and the training data read. An accepted sequence
// must have the documented shapes and finite values.
#include <cmath>

#include "ethead/flame/sequence.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

namespace {

void CheckFinite(const at::Tensor& t, const char* name) {
  const at::Tensor c = t.to(at::kFloat).contiguous();
  ethead::fuzz::TouchTensor(t, name);
  const float* x = c.data_ptr<float>();
  for (int64_t i = 0; i < c.numel(); ++i) {
    if (!std::isfinite(x[i])) ethead::fuzz::Finding(std::string("non-finite value in ") + name);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  static const std::string path = fuzz::TempPath("clip.npz");
  fuzz::WriteFile(path, data, size);
  fuzz::ExpectError(path, [&] {
    const flame::FlameSequence s = flame::ReadFlameSequence(path);
    const int64_t T = s.frames();
    if (s.exp.dim() != 2 || s.exp.size(1) != 50 || s.jaw.sizes() != at::IntArrayRef{T, 3} ||
        s.neck.sizes() != at::IntArrayRef{T, 3}) {
      fuzz::Finding("accepted sequence with the wrong shapes");
    }
    if (!(s.fps > 0) || !std::isfinite(s.fps)) fuzz::Finding("accepted sequence with bad fps");
    CheckFinite(s.exp, "exp");
    CheckFinite(s.jaw, "jaw");
    CheckFinite(s.neck, "neck");
    CheckFinite(s.shape, "shape");
  });
  return 0;
}
