// av::AvCache (the `ethead prep av` cache) on a cache folder written from
// the input: its first byte is a flag, the rest is split at the first
// "\n#ETHEAD-FILE#\n" into index.json and shards/shard_00000.npz. With the
// flag's low bit set, every shard's "bytes" in the index is set to the shard
// file's real size first (when the index parses), so that mutations of the
// shard get past the size check and reach the member reader. Every clip the
// index lists is read (up to 4); an accepted clip must have the shapes the
// index declares and finite values. Errors must name the folder.
#include <ATen/ATen.h>

#include <cmath>
#include <filesystem>

#include "ethead/av/av_cache.h"
#include "ethead/core/config.h"
#include "fuzz_tensor.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  if (size < 1) return 0;
  static const std::string dir = fuzz::TempPath("av-cache");
  fuzz::RemoveAll(dir);
  if (!std::filesystem::create_directories(dir + "/shards")) fuzz::Finding("cannot create " + dir);
  const bool fix_sizes = data[0] & 1;
  const std::string input(reinterpret_cast<const char*>(data + 1), size - 1);
  const std::string marker = "\n#ETHEAD-FILE#\n";
  const size_t cut = input.find(marker);
  std::string index = input.substr(0, cut);
  const std::string shard = cut == std::string::npos ? "" : input.substr(cut + marker.size());
  if (cut != std::string::npos)
    fuzz::WriteFile(dir + "/shards/shard_00000.npz", reinterpret_cast<const uint8_t*>(shard.data()),
                    shard.size());
  if (fix_sizes) {
    try {
      Json j = ParseJson(index, "index");
      if (j.is_object() && j.contains("shards") && j["shards"].is_array()) {
        for (auto& s : j["shards"])
          if (s.is_object()) s["bytes"] = static_cast<int64_t>(shard.size());
        index = j.dump();
      }
    } catch (const std::exception&) {
      // not JSON: written as it is, the reader's own error follows
    }
  }
  fuzz::WriteFile(dir + "/index.json", reinterpret_cast<const uint8_t*>(index.data()),
                  index.size());
  fuzz::ExpectError(dir, [&] {
    const av::AvCache cache = av::AvCache::Open(dir);
    const int64_t n = std::min<int64_t>(4, static_cast<int64_t>(cache.clips().size()));
    for (int64_t i = 0; i < n; ++i) {
      const av::AvClipInfo& info = cache.clips()[i];
      const av::AvClip c = cache.Clip(i);
      const int64_t t = info.frames, s = cache.face_size();
      if (c.frames.sizes() != at::IntArrayRef{t, s, s, 3} ||
          c.mel.sizes() != at::IntArrayRef{4 * t, cache.n_mels()} ||
          c.f0.sizes() != at::IntArrayRef{4 * t} || c.saliency.sizes() != at::IntArrayRef{4 * t})
        fuzz::Finding("accepted clip with shapes other than the index declares");
      fuzz::TouchTensor(c.frames, "frames");
      fuzz::TouchTensor(c.mel, "mel");
      fuzz::TouchTensor(c.f0, "f0");
      fuzz::TouchTensor(c.saliency, "saliency");
      for (const at::Tensor& x : {c.mel, c.saliency})
        if (!at::isfinite(x).all().item<bool>()) fuzz::Finding("accepted non-finite mel/saliency");
    }
  });
  return 0;
}
