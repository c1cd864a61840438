// flame::FlameModel::Load on any bytes as a model.npz. An accepted model
// must skin one neutral frame to finite vertices.
#include <ATen/ATen.h>

#include "ethead/flame/flame_model.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  static const std::string path = fuzz::TempPath("model.npz");
  fuzz::WriteFile(path, data, size);
  fuzz::ExpectError(path, [&] {
    const flame::FlameModel model = flame::FlameModel::Load(path);
    flame::FlameParams p;
    p.expression = at::zeros({1, 1, flame::kNumExpression});
    const at::Tensor v = model.Forward(p).vertices.contiguous();
    fuzz::TouchTensor(v, "vertices");
    const float* x = v.data_ptr<float>();
    for (int64_t i = 0; i < v.numel(); ++i) {
      if (!std::isfinite(x[i])) fuzz::Finding("a validated model skins to non-finite vertices");
    }
  });
  return 0;
}
