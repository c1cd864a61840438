#include "ethead/data/motion_dataset.h"

#include <ATen/ATen.h>
#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <filesystem>
#include <numeric>

#include "ethead/audio/decode.h"
#include "ethead/backbones/align.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"
#include "ethead/core/rates.h"
#include "ethead/data/protocols.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::data {
namespace fs = std::filesystem;

namespace {

std::string FindAudio(const fs::path& npz) {
  for (const auto& ext : audio::AudioFileExtensions()) {
    fs::path p = npz;
    p.replace_extension(ext);
    if (fs::exists(p)) return p.string();
  }
  return "";
}

// Motion arrays cut or padded (repeating the last frame) to `frames`.
at::Tensor FitFrames(const at::Tensor& x, int64_t frames) {
  const int64_t t = x.size(0);
  if (t == frames) return x;
  if (t > frames) return x.narrow(0, 0, frames).contiguous();
  return at::cat({x, x.narrow(0, t - 1, 1).expand({frames - t, x.size(1)})}, 0);
}

constexpr double kStdFloor = 1e-4;

}  // namespace

std::vector<ClipFiles> ListClips(const std::string& root) {
  ETHEAD_CHECK(fs::is_directory(root), "data folder '", root, "' does not exist");
  std::vector<std::string> exts = audio::AudioFileExtensions();
  exts.push_back(".npz");
  std::vector<ClipFiles> clips;
  std::vector<std::string> lone_npz, lone_audio, used_audio;
  const std::vector<std::string> files = io::ListFiles(root, exts);
  for (const std::string& file : files) {
    const fs::path p(file);
    if (p.extension() != ".npz") continue;
    const std::string audio = FindAudio(p);
    if (audio.empty()) {
      lone_npz.push_back(file);
      continue;
    }
    used_audio.push_back(fs::path(audio).lexically_normal().string());
    fs::path rel = p.lexically_relative(root);
    rel.replace_extension();
    clips.push_back({rel.generic_string(), file, audio});
  }
  std::sort(used_audio.begin(), used_audio.end());
  for (const std::string& file : files) {
    if (fs::path(file).extension() == ".npz") continue;
    if (!std::binary_search(used_audio.begin(), used_audio.end(),
                            fs::path(file).lexically_normal().string()))
      lone_audio.push_back(file);
  }
  // Reported, not silently dropped: a clip whose partner file is missing.
  auto report = [&](const std::vector<std::string>& lone, const char* what) {
    if (lone.empty()) return;
    std::string names;
    for (size_t i = 0; i < lone.size() && i < 5; ++i) names += (i ? ", '" : "'") + lone[i] + "'";
    if (lone.size() > 5) names += StrCat(", ... (", lone.size(), " in all)");
    spdlog::warn("data folder '{}': {} file(s) skipped, {}: {}", root, lone.size(), what, names);
  };
  report(lone_npz, "a .npz with no audio file of the same name beside it (not a clip)");
  report(lone_audio, "audio with no <clip>.npz motion beside it");
  std::sort(clips.begin(), clips.end(),
            [](const ClipFiles& a, const ClipFiles& b) { return a.name < b.name; });
  ETHEAD_CHECK(!clips.empty(), "data folder '", root,
               "' holds no clip (a <clip>.npz FLAME sequence with a <clip>.wav beside it)");
  return clips;
}

at::Tensor FaceMotion(const MotionClip& clip, int64_t jaw_dims) {
  return at::cat({clip.exp, clip.jaw.narrow(1, 0, jaw_dims)}, 1);
}

at::Tensor HeadMotion(const MotionClip& clip) {
  return flame::MatrixToSixD(flame::AxisAngleToMatrix(clip.neck));
}

std::vector<MotionClip> LoadClips(const std::string& root,
                                  const model::SpeechFeaturizer& featurizer,
                                  const LoadOptions& options) {
  const auto files = ListClips(root);
  if (!options.cache.empty()) {
    const std::string meta = (fs::path(options.cache) / "features.json").string();
    ETHEAD_CHECK(fs::exists(meta), "feature cache '", options.cache,
                 "' has no features.json (made by `ethead prep 3d`)");
    const Json cached = LoadJsonFile(meta);
    ETHEAD_CHECK(cached == ToJson(featurizer.config()), "feature cache '", options.cache,
                 "' was made with other features: ", cached.dump(), " vs the config's ",
                 ToJson(featurizer.config()).dump());
  }
  std::vector<MotionClip> clips(files.size());
  Progress progress("load " + root, static_cast<int64_t>(files.size()), "clips");
  for (size_t i = 0; i < files.size(); ++i) {
    const ClipFiles& f = files[i];
    MotionClip& c = clips[i];
    WithContext("clip '" + f.motion + "'", [&] {
      c.name = f.name;
      try {
        c.emotion = EmotionOfClip(f.name);
      } catch (const Error&) {
        c.emotion = "";
      }
      const flame::FlameSequence seq = flame::ReadFlameSequence(f.motion);
      ETHEAD_CHECK(std::abs(seq.fps - featurizer.config().fps) < 1e-6, "motion at ", seq.fps,
                   " fps, the features at ", featurizer.config().fps);
      const std::vector<float> signal = audio::LoadAudio(f.audio, kSpeechRate);
      const int64_t n = static_cast<int64_t>(signal.size());
      const int64_t frames = backbones::MotionFrames(n, kSpeechRate, seq.fps);
      ETHEAD_CHECK(std::abs(seq.frames() - frames) <= 1, "the motion has ", seq.frames(),
                   " frames but its audio '", f.audio, "' lasts ",
                   n / static_cast<double>(kSpeechRate), " s = ", frames, " frames at ", seq.fps,
                   " fps");
      c.exp = FitFrames(seq.exp.to(at::kFloat), frames);
      c.jaw = FitFrames(seq.jaw.to(at::kFloat), frames);
      c.neck = FitFrames(seq.neck.to(at::kFloat), frames);
      c.shape = seq.shape.to(at::kFloat).reshape({-1});
      if (options.keep_audio)
        c.audio = at::from_blob(const_cast<float*>(signal.data()), {n}, at::kFloat).clone();
      if (!options.cache.empty()) {
        const std::string path = (fs::path(options.cache) / (f.name + ".npz")).string();
        ETHEAD_CHECK(fs::exists(path), "no cached features '", path, "' (run `ethead prep 3d`)");
        const io::TensorMap m = io::ReadNpz(path);
        c.content = io::NpzGet(m, "content", path).to(at::kFloat);
        c.emotion_features = io::NpzGet(m, "emotion", path).to(at::kFloat);
        if (featurizer.enhancement_dim() > 0)
          c.enhancement = io::NpzGet(m, "enhancement", path).to(at::kFloat);
        if (featurizer.mase_dim() > 0) c.mase = io::NpzGet(m, "mase", path).to(at::kFloat);
      } else {
        model::SpeechFeatureFrames sf = featurizer.Compute(signal.data(), n);
        c.content = std::move(sf.content);
        c.emotion_features = std::move(sf.emotion);
        c.enhancement = std::move(sf.enhancement);
        c.mase = std::move(sf.mase);
      }
      if (featurizer.enhancement_dim() > 0)
        ETHEAD_CHECK(c.enhancement.dim() == 2 && c.enhancement.size(0) == frames &&
                         c.enhancement.size(1) == featurizer.enhancement_dim(),
                     "enhancement features of shape ", c.enhancement.sizes(), ", expected (",
                     frames, ", ", featurizer.enhancement_dim(), ")");
      if (featurizer.mase_dim() > 0)
        ETHEAD_CHECK(c.mase.dim() == 2 && c.mase.size(0) == frames &&
                         c.mase.size(1) == featurizer.mase_dim(),
                     "MASE features of shape ", c.mase.sizes(), ", expected (", frames, ", ",
                     featurizer.mase_dim(), ")");
      ETHEAD_CHECK(c.content.dim() == 2 && c.content.size(0) == frames &&
                       c.content.size(1) == featurizer.content_dim(),
                   "content features of shape ", c.content.sizes(), ", expected (", frames, ", ",
                   featurizer.content_dim(), ")");
      ETHEAD_CHECK(c.emotion_features.dim() == 2 && c.emotion_features.size(0) == frames &&
                       c.emotion_features.size(1) == featurizer.emotion_dim(),
                   "emotion features of shape ", c.emotion_features.sizes(), ", expected (", frames,
                   ", ", featurizer.emotion_dim(), ")");
    });
    progress.Advance();
  }
  progress.Finish();
  return clips;
}

int64_t WriteFeatureCache(const std::string& root, const std::string& cache,
                          const model::SpeechFeaturizer& featurizer) {
  const auto files = ListClips(root);
  io::CheckNoAlias(cache, {root});
  // Built aside and moved into place whole; features.json (written last) marks
  // a cache, so an existing folder is replaced only when it is one.
  io::AtomicDirectory dir(cache);
  Progress progress("prep 3d", static_cast<int64_t>(files.size()), "clips");
  for (const auto& f : files) {
    WithContext("clip '" + f.audio + "'", [&] {
      const std::vector<float> signal = audio::LoadAudio(f.audio, kSpeechRate);
      model::SpeechFeatureFrames sf =
          featurizer.Compute(signal.data(), static_cast<int64_t>(signal.size()));
      const fs::path out = dir.Path(f.name + ".npz");
      fs::create_directories(out.parent_path());
      io::TensorMap arrays{{"content", sf.content}, {"emotion", sf.emotion}};
      if (sf.enhancement.defined()) arrays["enhancement"] = sf.enhancement;
      if (sf.mase.defined()) arrays["mase"] = sf.mase;
      io::WriteNpz(out.string(), arrays);
    });
    progress.Advance();
  }
  progress.Finish();
  io::WriteFileAtomic(dir.Path("features.json"), ToJson(featurizer.config()).dump(2) + "\n");
  dir.Commit();
  return static_cast<int64_t>(files.size());
}

// --- statistics ------------------------------------------------------------

model::MotionStats ComputeMotionStats(const std::vector<MotionClip>& clips, int64_t jaw_dims) {
  ETHEAD_CHECK(!clips.empty(), "motion statistics: no clips");
  std::vector<at::Tensor> face, head, content, emotion, enhancement;
  for (const auto& c : clips) {
    if (c.enhancement.defined()) enhancement.push_back(c.enhancement.to(at::kDouble));
    face.push_back(FaceMotion(c, jaw_dims).to(at::kDouble));
    head.push_back(HeadMotion(c).to(at::kDouble));
    content.push_back(c.content.to(at::kDouble));
    emotion.push_back(c.emotion_features.to(at::kDouble));
  }
  auto moments = [](const std::vector<at::Tensor>& xs, at::Tensor* mean, at::Tensor* std) {
    const at::Tensor x = at::cat(xs, 0);
    *mean = x.mean(0).to(at::kFloat);
    *std = x.std(0, /*unbiased=*/false).clamp_min(kStdFloor).to(at::kFloat);
  };
  model::MotionStats s;
  moments(face, &s.face_mean, &s.face_std);
  moments(head, &s.head_mean, &s.head_std);
  moments(content, &s.content_mean, &s.content_std);
  moments(emotion, &s.emotion_mean, &s.emotion_std);
  if (!enhancement.empty()) {
    ETHEAD_CHECK(enhancement.size() == clips.size(),
                 "motion statistics: some clips lack the enhancement features");
    moments(enhancement, &s.enhancement_mean, &s.enhancement_std);
  }
  return s;
}

void NormaliseFeatures(const model::MotionStats& stats, std::vector<MotionClip>& clips) {
  for (auto& c : clips) {
    c.content = stats.NormaliseContent(c.content);
    c.emotion_features = stats.NormaliseEmotion(c.emotion_features);
    if (c.enhancement.defined()) {
      ETHEAD_CHECK(stats.enhancement_mean.defined(), "clip '", c.name,
                   "': enhancement features, but the statistics have none");
      c.enhancement = stats.NormaliseEnhancement(c.enhancement);
    }
  }
}

// --- windows ---------------------------------------------------------------

WindowSampler::WindowSampler(const std::vector<MotionClip>& clips, const model::MotionStats& stats,
                             int64_t jaw_dims, int64_t window, int64_t prefix,
                             int64_t num_timesteps, uint64_t seed, int64_t rank, int64_t world)
    : clips_(clips),
      jaw_dims_(jaw_dims),
      window_(window),
      prefix_(prefix),
      num_timesteps_(num_timesteps),
      rank_(rank),
      world_(world),
      seed_(seed) {
  ETHEAD_CHECK(!clips.empty(), "window sampler: no clips");
  ETHEAD_CHECK(world >= 1 && rank >= 0 && rank < world, "window sampler: rank ", rank,
               " outside a world of ", world);
  for (const auto& c : clips) {
    face_.push_back(stats.NormaliseFace(FaceMotion(c, jaw_dims)));
    head_.push_back(stats.NormaliseHead(HeadMotion(c)));
  }
}

const std::vector<int64_t>& WindowSampler::Order(int64_t epoch) {
  if (epoch != order_epoch_) {
    order_.resize(clips_.size());
    std::iota(order_.begin(), order_.end(), 0);
    auto engine = MakeEngine(seed_, static_cast<uint64_t>(epoch) * 2 + 1);
    std::shuffle(order_.begin(), order_.end(), engine);
    order_epoch_ = epoch;
  }
  return order_;
}

int64_t WindowSampler::epoch() const { return drawn_ / static_cast<int64_t>(clips_.size()); }

WindowBatch WindowSampler::Next(int64_t batch) {
  const int64_t n = static_cast<int64_t>(clips_.size());
  const int64_t tw = window_, tp = prefix_, l = tp + tw;
  std::vector<at::Tensor> face, head, content, emotion, enhancement, mase, shape, first, padding,
      exp, jaw, neck, audio, fnoise, hnoise, timesteps;
  WindowBatch b;
  for (int64_t k = 0; k < batch; ++k) {
    const int64_t g = drawn_ + rank_ + k * world_;  // global draw index
    const int64_t epoch = g / n, pos = g % n;
    const int64_t ci = Order(epoch)[pos];
    const MotionClip& c = clips_[ci];
    const int64_t t = c.frames();
    // One engine per draw: identical on every rank and after a resume.
    auto engine = MakeEngine(seed_, (static_cast<uint64_t>(g) + 1) * 2);
    int64_t start = std::uniform_int_distribution<int64_t>(0, std::max<int64_t>(t - tw, 0))(engine);
    const bool is_first = start < tp;
    if (is_first) start = 0;
    const int64_t from = start - tp;
    // Frame indices of the L slots, clamped into the clip; flags for padding.
    std::vector<int64_t> idx(l);
    std::vector<uint8_t> pad(l);
    for (int64_t i = 0; i < l; ++i) {
      const int64_t f = from + i;
      idx[i] = std::clamp<int64_t>(f, 0, t - 1);
      pad[i] = f >= t;
    }
    const at::Tensor index = at::tensor(idx, at::kLong);
    at::Tensor fm = face_[ci].index_select(0, index), hm = head_[ci].index_select(0, index);
    at::Tensor cf = c.content.index_select(0, index);
    at::Tensor ef = c.emotion_features.index_select(0, index);
    if (is_first && tp > 0) {
      // The prefix of a first window is the learned start prefix (the
      // trainer fills motion and content); emotion repeats the first frame,
      // as the sampler does.
      fm.narrow(0, 0, tp).zero_();
      hm.narrow(0, 0, tp).zero_();
      cf.narrow(0, 0, tp).zero_();
    }
    face.push_back(fm);
    head.push_back(hm);
    content.push_back(cf);
    emotion.push_back(ef);
    // Enhancement and MASE frames: the emotion's convention (a first window's
    // prefix repeats frame 0, which the clamped indices give).
    if (c.enhancement.defined()) enhancement.push_back(c.enhancement.index_select(0, index));
    if (c.mase.defined()) mase.push_back(c.mase.index_select(0, index));
    shape.push_back(c.shape);
    first.push_back(at::scalar_tensor(is_first, at::kBool));
    padding.push_back(at::tensor(std::vector<uint8_t>(pad), at::kByte).to(at::kBool));
    exp.push_back(c.exp.index_select(0, index));
    jaw.push_back(c.jaw.index_select(0, index));
    neck.push_back(c.neck.index_select(0, index));
    if (c.audio.defined()) {
      // Audio of the L slots: 640 samples per frame at 25 fps, zeros outside.
      const auto spf = static_cast<int64_t>(kSpeechRate / kMotionFps), total = c.audio.size(0);
      at::Tensor a = at::zeros({l * spf}, at::kFloat);
      const int64_t s0 = from * spf;
      const int64_t lo = std::max<int64_t>(s0, 0), hi = std::min<int64_t>(s0 + l * spf, total);
      if (hi > lo) a.narrow(0, lo - s0, hi - lo).copy_(c.audio.narrow(0, lo, hi - lo));
      audio.push_back(a);
    }
    at::Generator gen = at::detail::createCPUGenerator(engine());
    fnoise.push_back(at::randn({tw, fm.size(1)}, gen, at::kFloat));
    hnoise.push_back(at::randn({tw, hm.size(1)}, gen, at::kFloat));
    timesteps.push_back(at::scalar_tensor(
        std::uniform_int_distribution<int64_t>(1, num_timesteps_)(engine), at::kLong));
    b.names.push_back(c.name);
  }
  drawn_ += batch * world_;
  b.face = at::stack(face);
  b.head = at::stack(head);
  b.content = at::stack(content);
  b.emotion = at::stack(emotion);
  if (!enhancement.empty()) b.enhancement = at::stack(enhancement);
  if (!mase.empty()) b.mase = at::stack(mase);
  b.shape = at::stack(shape);
  b.first = at::stack(first);
  b.padding = at::stack(padding);
  b.exp = at::stack(exp);
  b.jaw = at::stack(jaw);
  b.neck = at::stack(neck);
  if (!audio.empty()) b.audio = at::stack(audio);
  b.face_noise = at::stack(fnoise);
  b.head_noise = at::stack(hnoise);
  b.timesteps = at::stack(timesteps);
  return b;
}

Json WindowSampler::State() const { return {{"drawn", drawn_}, {"epoch", epoch()}}; }

void WindowSampler::SetState(const Json& state) {
  ETHEAD_CHECK(state.contains("drawn") && state["drawn"].is_number_integer(),
               "sampler state without 'drawn': ", state.dump());
  drawn_ = state["drawn"].get<int64_t>();
}

}  // namespace ethead::data
