// The config chain a tool runs (ResolveConfig): the struct's defaults, a
// user's JSON file, --set overrides, FromJson with validation, on a real
// nested config (audio::FeatureConfig, configs/features.json). The input is
// the file's text; each line after it that starts with "--set " is one
// override. Every stage's error must name its source (the file or "--set");
// an accepted config must survive ToJson -> FromJson unchanged.
#include "ethead/audio/features.h"
#include "ethead/core/config.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::string marker = "\n--set ";
  size_t cut = input.find(marker);
  const std::string text = input.substr(0, cut);
  std::vector<std::string> sets;
  while (cut != std::string::npos) {
    const size_t begin = cut + marker.size();
    cut = input.find(marker, begin);
    sets.push_back(input.substr(begin, cut == std::string::npos ? cut : cut - begin));
  }
  static const std::string path = fuzz::TempPath("config.json");
  fuzz::WriteFile(path, reinterpret_cast<const uint8_t*>(text.data()), text.size());

  const audio::FeatureConfig defaults{};
  Json j = ToJson(defaults);
  if (!fuzz::ExpectError(path, [&] { MergeJson(j, LoadJsonFile(path), "'" + path + "'"); })) {
    return 0;
  }
  for (const std::string& s : sets) {
    if (!fuzz::ExpectError("--set", [&] { ApplyOverride(j, s); })) return 0;
  }
  fuzz::ExpectError(path, [&] {
    const auto config = WithContext(
        "config '" + path + "'", [&] { return FromJson<audio::FeatureConfig>(j, "", defaults); });
    const Json out = ToJson(config);
    if (ToJson(FromJson<audio::FeatureConfig>(out)) != out) {
      fuzz::Finding("ToJson(FromJson(ToJson(config))) != ToJson(config)");
    }
    out.dump();
  });
  return 0;
}
