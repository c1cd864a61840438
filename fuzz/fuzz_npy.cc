// io::DecodeNpy on any bytes. An accepted array must survive EncodeNpy and a
// second DecodeNpy unchanged (byte-identical re-encoding).
#include "ethead/io/npy.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  const std::string origin = "fuzz-input.npy";
  fuzz::ExpectError(origin, [&] {
    const at::Tensor t = io::DecodeNpy(bytes, origin);
    fuzz::TouchTensor(t, origin);
    const std::string again = io::EncodeNpy(t);
    const std::string third = io::EncodeNpy(io::DecodeNpy(again, "re-encoded"));
    if (again != third) fuzz::Finding("EncodeNpy(DecodeNpy(EncodeNpy(x))) != EncodeNpy(x)");
  });
  return 0;
}
