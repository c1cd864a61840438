// io::ReadNpz on any bytes as a file: the zip container (stored and deflated
// members, CRC-32) and each member's .npy image.
#include "ethead/io/npy.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  static const std::string path = fuzz::TempPath("input.npz");
  fuzz::WriteFile(path, data, size);
  fuzz::ExpectError(path, [&] {
    const io::TensorMap arrays = io::ReadNpz(path);
    for (const auto& [name, t] : arrays) fuzz::TouchTensor(t, name);
    if (!arrays.empty()) io::NpzGet(arrays, arrays.begin()->first, path);
  });
  return 0;
}
