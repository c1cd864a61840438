#include "ethead/av/av_cache.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <list>
#include <map>
#include <mutex>
#include <numeric>
#include <set>

#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/random.h"
#include "ethead/core/rates.h"
#include "ethead/flame/mesh_export.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npz_reader.h"

namespace ethead::av {
namespace fs = std::filesystem;

struct AvCache::Impl {
  std::string dir, index_path;
  Json index;
  std::vector<AvClipInfo> clips;
  double mel_mean = 0, mel_std = 1;
  int64_t face_size = 0, n_mels = 0;
  // A small LRU of decoded clips.
  mutable std::mutex mu;
  mutable std::list<std::pair<int64_t, AvClip>> lru;
  mutable int64_t lru_bytes = 0;
  int64_t cache_bytes = int64_t{1} << 30;
};

namespace {

const Json& Key(const Json& obj, const std::string& key, const std::string& where) {
  ETHEAD_CHECK(obj.is_object() && obj.contains(key), where, ": missing key '", key, "'");
  return obj.at(key);
}

int64_t IntKey(const Json& obj, const std::string& key, const std::string& where) {
  const Json& v = Key(obj, key, where);
  ETHEAD_CHECK(v.is_number_integer(), where, ": '", key, "' must be an integer, got ", v.dump());
  return v.get<int64_t>();
}

double NumKey(const Json& obj, const std::string& key, const std::string& where) {
  const Json& v = Key(obj, key, where);
  ETHEAD_CHECK(v.is_number() && std::isfinite(v.get<double>()), where, ": '", key,
               "' must be a finite number, got ", v.dump());
  return v.get<double>();
}

std::string StrKey(const Json& obj, const std::string& key, const std::string& where) {
  const Json& v = Key(obj, key, where);
  ETHEAD_CHECK(v.is_string(), where, ": '", key, "' must be a string, got ", v.dump());
  return v.get<std::string>();
}

int64_t ClipBytes(const AvClip& c) {
  return c.frames.numel() + 4 * (c.mel.numel() + c.f0.numel() + c.saliency.numel());
}

}  // namespace

AvCache AvCache::Open(const std::string& dir) {
  auto impl = std::make_shared<Impl>();
  impl->dir = dir;
  impl->index_path = (fs::path(dir) / "index.json").string();
  const std::string& ip = impl->index_path;
  ETHEAD_CHECK(fs::is_directory(dir), "audio-visual cache '", dir, "' does not exist");
  ETHEAD_CHECK(fs::is_regular_file(ip), "'", dir,
               "' is not an audio-visual cache (no index.json; `ethead prep av` writes one)");
  impl->index = ParseJson(io::ReadFile(ip), ip);  // errors name the file; nesting bounded
  const Json& j = impl->index;
  const std::string w = "'" + ip + "'";
  // contains + is_string first: Json::value throws nlohmann's type_error for
  // a "format" that is not a string (found by fuzz_av_cache in CI).
  ETHEAD_CHECK(j.is_object() && j.contains("format") && j["format"].is_string() &&
                   j["format"].get<std::string>() == kAvCacheFormat,
               w, ": not an ethead audio-visual cache index (format must be \"", kAvCacheFormat,
               "\")");
  ETHEAD_CHECK(IntKey(j, "version", w) == kAvCacheVersion, w, ": version ", j["version"].dump(),
               ", this build reads version ", kAvCacheVersion);
  ETHEAD_CHECK(NumKey(j, "fps", w) == kMotionFps, w, ": fps must be ", kMotionFps, ", got ",
               j["fps"].dump());
  ETHEAD_CHECK(IntKey(j, "sample_rate", w) == kSpeechRate, w, ": sample_rate must be ", kSpeechRate,
               ", got ", j["sample_rate"].dump());
  impl->face_size = IntKey(j, "face_size", w);
  ETHEAD_CHECK(impl->face_size > 0, w, ": face_size must be positive");
  impl->mel_mean = NumKey(j, "mel_mean", w);
  impl->mel_std = NumKey(j, "mel_std", w);
  ETHEAD_CHECK(impl->mel_std > 0, w, ": mel_std must be positive, got ", impl->mel_std);
  const Json& fe = Key(j, "front_end", w);
  impl->n_mels = IntKey(Key(fe, "mel", w + " front_end"), "n_mels", w + " front_end.mel");
  ETHEAD_CHECK(impl->n_mels > 0, w, ": front_end.mel.n_mels must be positive");
  const std::string baseline = StrKey(j, "baseline", w);
  ETHEAD_CHECK(baseline == "speaker" || baseline == "clip", w,
               ": baseline must be \"speaker\" or \"clip\", got \"", baseline, "\"");

  // Shards: each file present with its recorded size.
  std::map<std::string, int64_t> shard_clips;
  const Json& shards = Key(j, "shards", w);
  ETHEAD_CHECK(shards.is_array(), w, ": 'shards' must be an array");
  for (size_t s = 0; s < shards.size(); ++s) {
    const std::string sw = w + " shards[" + std::to_string(s) + "]";
    const std::string file = StrKey(shards[s], "file", sw);
    const int64_t bytes = IntKey(shards[s], "bytes", sw);
    const int64_t n = IntKey(shards[s], "clips", sw);
    const fs::path p = fs::path(dir) / file;
    std::error_code ec;
    ETHEAD_CHECK(fs::is_regular_file(p, ec), "shard '", p.string(), "' listed in ", w,
                 " is missing");
    const auto size = static_cast<int64_t>(fs::file_size(p, ec));
    ETHEAD_CHECK(size == bytes, "shard '", p.string(), "' has ", size, " bytes, the index records ",
                 bytes, " (truncated or replaced)");
    ETHEAD_CHECK(shard_clips.emplace(file, n).second, sw, ": shard '", file, "' listed twice");
  }
  const Json& clips = Key(j, "clips", w);
  ETHEAD_CHECK(clips.is_array(), w, ": 'clips' must be an array");
  std::set<std::string> names;
  std::map<std::string, int64_t> counted;
  for (size_t c = 0; c < clips.size(); ++c) {
    const std::string cw = w + " clips[" + std::to_string(c) + "]";
    AvClipInfo info;
    info.name = StrKey(clips[c], "name", cw);
    ETHEAD_CHECK(!info.name.empty() && names.insert(info.name).second, cw, ": name '", info.name,
                 "' empty or repeated");
    info.speaker = StrKey(clips[c], "speaker", cw);
    info.source = StrKey(clips[c], "source", cw);
    const Json& e = Key(clips[c], "emotion", cw);
    if (!e.is_null()) {
      ETHEAD_CHECK(e.is_number_integer() && e.get<int64_t>() >= 1 && e.get<int64_t>() <= 8, cw,
                   ": emotion must be null or 1..8, got ", e.dump());
      info.emotion = e.get<int64_t>();
    }
    info.frames = IntKey(clips[c], "frames", cw);
    info.mel_frames = IntKey(clips[c], "mel_frames", cw);
    ETHEAD_CHECK(info.frames > 0 && info.frames <= flame::kMaxSequenceFrames, cw,
                 ": frames must be in [1, ", flame::kMaxSequenceFrames,
                 "] (4 hours at 25 fps), got ", info.frames);
    ETHEAD_CHECK(info.mel_frames == kMelPerVideoFrame * info.frames, cw, ": mel_frames ",
                 info.mel_frames, " != 4 x frames ", info.frames);
    info.shard = StrKey(clips[c], "shard", cw);
    ETHEAD_CHECK(shard_clips.count(info.shard), cw, ": shard '", info.shard,
                 "' is not in the index's shards");
    ++counted[info.shard];
    impl->clips.push_back(std::move(info));
  }
  for (const auto& [file, n] : shard_clips)
    ETHEAD_CHECK(counted[file] == n, w, ": shard '", file, "' records ", n,
                 " clips, the clip list has ", counted[file]);
  AvCache cache;
  cache.impl_ = std::move(impl);
  return cache;
}

const std::vector<AvClipInfo>& AvCache::clips() const { return impl_->clips; }
double AvCache::mel_mean() const { return impl_->mel_mean; }
double AvCache::mel_std() const { return impl_->mel_std; }
int64_t AvCache::face_size() const { return impl_->face_size; }
int64_t AvCache::n_mels() const { return impl_->n_mels; }
const std::string& AvCache::dir() const { return impl_->dir; }
const Json& AvCache::index() const { return impl_->index; }
void AvCache::set_cache_bytes(int64_t bytes) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->cache_bytes = bytes;
}

AvClip AvCache::Clip(int64_t i) const {
  ETHEAD_CHECK(i >= 0 && i < static_cast<int64_t>(impl_->clips.size()), "AvCache: clip ", i,
               " out of range (", impl_->clips.size(), " clips)");
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    for (auto it = impl_->lru.begin(); it != impl_->lru.end(); ++it) {
      if (it->first != i) continue;
      impl_->lru.splice(impl_->lru.begin(), impl_->lru, it);
      return impl_->lru.front().second;
    }
  }
  const AvClipInfo& info = impl_->clips[i];
  const std::string path = (fs::path(impl_->dir) / info.shard).string();
  const io::NpzReader npz(path);
  const int64_t t = info.frames, m = info.mel_frames, s = impl_->face_size;
  auto get = [&](const std::string& key, at::ScalarType dtype, std::vector<int64_t> shape) {
    const std::string member = info.name + "/" + key;
    ETHEAD_CHECK(npz.Has(member), "shard '", path, "': member '", member, "' is missing");
    at::Tensor x = npz.Read(member);
    ETHEAD_CHECK(x.scalar_type() == dtype, "shard '", path, "': member '", member, "' has dtype ",
                 x.scalar_type(), ", expected ", dtype);
    ETHEAD_CHECK(x.sizes() == at::IntArrayRef(shape), "shard '", path, "': member '", member,
                 "' has shape ", x.sizes(), ", expected ", at::IntArrayRef(shape));
    return x;
  };
  AvClip c;
  c.frames = get("frames", at::kByte, {t, s, s, 3});
  c.mel = get("mel", at::kFloat, {m, impl_->n_mels});
  c.f0 = get("f0", at::kFloat, {m});
  c.saliency = get("saliency", at::kFloat, {m});
  ETHEAD_CHECK(
      at::isfinite(c.mel).all().item<bool>() && at::isfinite(c.saliency).all().item<bool>(),
      "shard '", path, "': clip '", info.name, "' has NaN/Inf in mel or saliency");
  std::lock_guard<std::mutex> lock(impl_->mu);
  const int64_t bytes = ClipBytes(c);
  if (bytes <= impl_->cache_bytes) {
    impl_->lru.emplace_front(i, c);
    impl_->lru_bytes += bytes;
    while (impl_->lru_bytes > impl_->cache_bytes && !impl_->lru.empty()) {
      impl_->lru_bytes -= ClipBytes(impl_->lru.back().second);
      impl_->lru.pop_back();
    }
  }
  return c;
}

// --- windows -----------------------------------------------------------------

AvWindowSampler::AvWindowSampler(const AvCache& cache, int64_t window, int64_t batch, uint64_t seed,
                                 int64_t rank, int64_t world)
    : cache_(cache), window_(window), batch_(batch), rank_(rank), world_(world), seed_(seed) {
  ETHEAD_CHECK(window >= 1, "AvWindowSampler: window must be positive, got ", window);
  ETHEAD_CHECK(batch >= 1, "AvWindowSampler: batch must be positive, got ", batch);
  ETHEAD_CHECK(world >= 1 && rank >= 0 && rank < world, "AvWindowSampler: rank ", rank,
               " outside a world of ", world);
  const auto& clips = cache.clips();
  for (size_t i = 0; i < clips.size(); ++i) {
    if (clips[i].frames >= window) {
      usable_.push_back(static_cast<int64_t>(i));
    } else {
      too_short_.push_back(clips[i].name);
    }
  }
  ETHEAD_CHECK(!usable_.empty(), "audio-visual cache '", cache.dir(), "': no clip has the ", window,
               " frames of one window (", clips.size(), " clips, all shorter)");
  if (!too_short_.empty()) {
    std::string list;
    for (const auto& n : too_short_) list += (list.empty() ? "" : ", ") + n;
    spdlog::warn("{}: {} of {} clips are shorter than one window of {} frames and are skipped: {}",
                 cache.dir(), too_short_.size(), clips.size(), window, list);
  }
}

const std::vector<int64_t>& AvWindowSampler::Order(int64_t epoch) {
  if (epoch != order_epoch_) {
    order_ = usable_;
    auto engine = MakeEngine(seed_, static_cast<uint64_t>(epoch) * 2 + 1);
    std::shuffle(order_.begin(), order_.end(), engine);
    order_epoch_ = epoch;
  }
  return order_;
}

int64_t AvWindowSampler::epoch() const { return drawn_ / static_cast<int64_t>(usable_.size()); }

AvWindowBatch AvWindowSampler::Next() {
  const auto n = static_cast<int64_t>(usable_.size());
  const int64_t w = window_, mw = kMelPerVideoFrame * window_;
  std::vector<at::Tensor> mel, sal, frames;
  std::vector<int64_t> emotion;
  AvWindowBatch b;
  for (int64_t k = 0; k < batch_; ++k) {
    const int64_t g = drawn_ + rank_ + k * world_;  // global draw index
    const int64_t ci = Order(g / n)[g % n];
    const AvClipInfo& info = cache_.clips()[ci];
    auto engine = MakeEngine(seed_, (static_cast<uint64_t>(g) + 1) * 2);
    const int64_t start = std::uniform_int_distribution<int64_t>(0, info.frames - w)(engine);
    const AvClip c = cache_.Clip(ci);
    mel.push_back(c.mel.narrow(0, kMelPerVideoFrame * start, mw));
    sal.push_back(c.saliency.narrow(0, kMelPerVideoFrame * start, mw));
    frames.push_back(c.frames.narrow(0, start, w).permute({0, 3, 1, 2}));
    emotion.push_back(info.emotion);
    b.clips.push_back(info.name);
    b.starts.push_back(start);
  }
  drawn_ += batch_ * world_;
  b.mel = at::stack(mel);
  b.saliency = at::stack(sal);
  b.frames = at::stack(frames).contiguous();
  b.emotion = at::tensor(emotion, at::kLong);
  return b;
}

Json AvWindowSampler::State() const { return {{"drawn", drawn_}, {"epoch", epoch()}}; }

void AvWindowSampler::SetState(const Json& state) {
  ETHEAD_CHECK(state.is_object() && state.contains("drawn") && state["drawn"].is_number_integer() &&
                   state["drawn"].get<int64_t>() >= 0,
               "audio-visual sampler state without a valid 'drawn': ", state.dump());
  drawn_ = state["drawn"].get<int64_t>();
}

}  // namespace ethead::av
