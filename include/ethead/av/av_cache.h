// The audio-visual pre-training cache that `ethead prep av` writes
// (docs/mase-data.md): <cache>/index.json and <cache>/shards/shard_NNNNN.npz
// with, per clip, <name>/frames (T, H, W, 3) uint8 RGB face crops at 25 fps,
// <name>/mel (4 T, n_mels) float32 log-Mel at 100 fps, <name>/f0 (4 T,)
// float32 Hz and <name>/saliency (4 T,) float32 |z(log F0)|. AvCache opens
// and validates it and reads one clip at a time (a shard is never read
// whole); AvWindowSampler draws the pre-trainer's random windows.
#ifndef ETHEAD_AV_AV_CACHE_H_
#define ETHEAD_AV_AV_CACHE_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ethead/core/config.h"

namespace ethead::av {

inline constexpr const char* kAvCacheFormat = "ethead-av-cache";
inline constexpr int64_t kAvCacheVersion = 1;
// Log-Mel frames per video frame (100 fps / 25 fps).
inline constexpr int64_t kMelPerVideoFrame = 4;

struct AvClipInfo {
  std::string name, speaker, source;
  int64_t emotion = 0;  // RAVDESS code 1..8, 0 = unknown
  int64_t frames = 0, mel_frames = 0;
  std::string shard;  // relative to the cache folder
};

// One clip's arrays (host tensors).
struct AvClip {
  at::Tensor frames;    // (T, H, W, 3) uint8 RGB
  at::Tensor mel;       // (4 T, n_mels) float32
  at::Tensor f0;        // (4 T,) float32, Hz, 0 unvoiced
  at::Tensor saliency;  // (4 T,) float32
};

struct AvWindowBatch {  // host tensors
  at::Tensor mel;       // (B, 4 W, n_mels) float32
  at::Tensor saliency;  // (B, 4 W) float32
  at::Tensor frames;    // (B, W, 3, H, W) uint8 (channels first, as the model wants)
  at::Tensor emotion;   // (B,) int64, 0 = unknown
  std::vector<std::string> clips;
  std::vector<int64_t> starts;  // (B,) first video frame of each window
};

class AvCache {
 public:
  // Reads and validates index.json (format, version, rates, every clip's
  // fields, M = 4 T, shard references) and checks every shard file exists
  // with the size the index records. Errors name the file and the key.
  static AvCache Open(const std::string& dir);

  const std::vector<AvClipInfo>& clips() const;
  double mel_mean() const;
  double mel_std() const;
  int64_t face_size() const;
  int64_t n_mels() const;
  const std::string& dir() const;
  const Json& index() const;  // the whole index.json

  // Clip `i`'s arrays, read from its shard (the last few clips are kept in
  // memory, up to `cache_bytes`). A member that is missing, corrupt or of the
  // wrong shape or dtype is an ethead::Error naming the shard and the member.
  // Thread-safe.
  AvClip Clip(int64_t i) const;
  void set_cache_bytes(int64_t bytes);

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

// Random windows of `window` video frames (and the 4 x window log-Mel frames
// they span). Clips shorter than one window are left out with one warning
// listing them; a cache where no clip fits is an error naming the cache and
// the window. Clips come in a shuffled order per epoch, each window at a
// uniformly random start in [0, T - window]. Every draw is a function of
// (seed, epoch, position in the epoch's order) only, so the state is one
// counter: a resumed run draws the same windows, and `world` processes that
// each take every `world`-th position from `rank` on together draw what one
// process draws with a `world` times larger batch (as data::WindowSampler).
class AvWindowSampler {
 public:
  AvWindowSampler(const AvCache& cache, int64_t window, int64_t batch, uint64_t seed,
                  int64_t rank = 0, int64_t world = 1);
  AvWindowBatch Next();
  Json State() const;  // {"drawn": n, "epoch": e}
  void SetState(const Json& state);
  // Indices into cache.clips() of the clips long enough for a window.
  const std::vector<int64_t>& usable() const { return usable_; }
  const std::vector<std::string>& too_short() const { return too_short_; }
  int64_t epoch() const;

 private:
  const std::vector<int64_t>& Order(int64_t epoch);
  AvCache cache_;
  int64_t window_, batch_, rank_, world_;
  uint64_t seed_;
  std::vector<int64_t> usable_;
  std::vector<std::string> too_short_;
  std::vector<int64_t> order_;
  int64_t order_epoch_ = -1;
  int64_t drawn_ = 0;  // windows drawn by all ranks together
};

}  // namespace ethead::av

#endif  // ETHEAD_AV_AV_CACHE_H_
