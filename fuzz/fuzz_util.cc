#include "fuzz_util.h"

#include <ATen/Parallel.h>

#include <filesystem>
#include <fstream>

#include "ethead/core/logging.h"

namespace ethead::fuzz {

void Init() {
  spdlog::set_level(spdlog::level::off);
  at::set_num_threads(1);
}

std::string TempPath(const std::string& name) {
  const char* tmp = std::getenv("TMPDIR");
  return std::string(tmp && *tmp ? tmp : "/tmp") + "/ethead-fuzz-" + std::to_string(getpid()) +
         "-" + name;
}

void WriteFile(const std::string& path, const uint8_t* data, size_t size) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!f) Finding("cannot write the temporary file " + path);
}

void RemoveAll(const std::string& path) {
  std::error_code ec;
  std::filesystem::remove_all(path, ec);
}

uint64_t TouchBytes(const void* data, size_t size) {
  const auto* p = static_cast<const volatile uint8_t*>(data);
  uint64_t sum = 0;
  for (size_t i = 0; i < size; ++i) sum += p[i];
  return sum;
}

}  // namespace ethead::fuzz
