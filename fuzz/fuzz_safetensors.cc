// io::SafeTensorsFile on any bytes as a file: header length, JSON header,
// dtypes, shapes, offsets. Every accepted tensor is read in full, and its
// byte range must match numel x element size.
#include "ethead/io/safetensors.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  static const std::string path = fuzz::TempPath("input.safetensors");
  fuzz::WriteFile(path, data, size);
  fuzz::ExpectError(path, [&] {
    const io::SafeTensorsFile file(path);
    for (const std::string& name : file.names()) {
      const io::SafeTensorInfo& info = file.info(name);
      const at::Tensor t = file.Get(name);
      fuzz::TouchTensor(t, name);
      if (info.end - info.begin != static_cast<uint64_t>(t.numel()) * t.element_size()) {
        fuzz::Finding("tensor '" + name + "': byte range does not match its shape and dtype");
      }
    }
    for (const auto& [key, value] : file.metadata()) fuzz::TouchBytes(value.data(), value.size());
  });
  return 0;
}
