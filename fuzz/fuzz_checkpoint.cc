// io::LoadCheckpoint on a checkpoint folder written from the input: the input
// is split at each "\n#ETHEAD-FILE#\n" into model.safetensors, config.json,
// state.json and optimizer.safetensors (in that order; missing parts are
// absent files). Errors must name the folder.
#include <filesystem>

#include "ethead/io/checkpoint.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  static const std::string dir = fuzz::TempPath("step_00000001");
  static const char* kFiles[] = {"model.safetensors", "config.json", "state.json",
                                 "optimizer.safetensors"};
  fuzz::RemoveAll(dir);
  if (!std::filesystem::create_directory(dir)) fuzz::Finding("cannot create " + dir);
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::string marker = "\n#ETHEAD-FILE#\n";
  size_t begin = 0;
  for (const char* name : kFiles) {
    if (begin > input.size()) break;
    size_t end = input.find(marker, begin);
    if (end == std::string::npos) end = input.size();
    fuzz::WriteFile(dir + "/" + name, data + begin, end - begin);
    begin = end + marker.size();
  }
  fuzz::ExpectError(dir, [&] {
    const io::Checkpoint c = io::LoadCheckpoint(dir, /*with_optimizer=*/true);
    for (const auto& [name, t] : c.model) fuzz::TouchTensor(t, name);
    for (const auto& [name, t] : c.optimizer) fuzz::TouchTensor(t, name);
    c.config.dump();
    c.state.dump();
  });
  return 0;
}
