// The audio-visual cache end to end: synthetic-corpus videos (1 speaker, 2
// sentences, 64 px) -> `ethead prep av` -> AvCache -> AvWindowSampler, plus
// resume, the bad inputs (no audio, no frames, too short, a corrupt shard, an
// output folder that is not a cache) and the check that the rendered video
// moves with the corpus's motion.
#include "ethead/av/av_cache.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>

#include "common/test_util.h"
#include "ethead/audio/write.h"
#include "ethead/av/av_prep.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/file_util.h"
#include "ethead/render/preview.h"
#include "ethead/synth/synthetic_corpus.h"

namespace ethead::av {
namespace {

namespace fs = std::filesystem;
using ethead::testing::RunCommand;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kCli = ETHEAD_CLI;

// Emotion 1 (neutral, statement 1 and 2), 5 (angry, strong) and 3 (happy):
// three clips of the corpus are enough and keep the test fast.
const std::vector<std::string> kClips = {"03-01-01-01-01-01-01", "03-01-05-02-02-01-01",
                                         "03-01-03-01-01-02-01"};

// One scratch folder for the whole test: ctest runs every TEST in a process
// of its own, so the corpus and the cache are built once, in one TEST below.
std::unique_ptr<TempDir> root;
std::string Path(const std::string& rel) { return *root / rel; }

void BuildCorpusAndCache() {
  root = std::make_unique<TempDir>();
  const TempDir* root_ = root.get();
  // Three clips of the corpus `ethead synth --speakers 1 --sentences 2
  // --video --video-size 64` writes, rendered the way tools/synth.cc renders
  // them (the whole 60-clip corpus would take minutes on llvmpipe).
  synth::SyntheticCorpusConfig config;
  config.speakers = 1;
  config.sentences = 2;
  std::vector<synth::ClipSpec> specs;
  for (const synth::ClipSpec& s : synth::PlanCorpus(config))
    if (std::find(kClips.begin(), kClips.end(), s.name) != kClips.end()) specs.push_back(s);
  ASSERT_EQ(specs.size(), kClips.size());
  const std::vector<synth::SyntheticClip> clips = synth::GenerateClips(specs, 0, 2);
  const flame::FlameModel model =
      flame::FlameModel::FromArrays(flame::MakeSyntheticFlame(0).model, "synthetic FLAME");
  io::MakeDirs(*root_ / "videos");
  io::MakeDirs(*root_ / "motion");
  for (const synth::SyntheticClip& c : clips) {
    const std::string wav = *root_ / ("videos/" + c.spec.name + ".wav");
    audio::WriteWav16(wav, c.audio, synth::kCorpusSampleRate);
    flame::WriteFlameSequence(*root_ / ("motion/" + c.spec.name + ".npz"), c.motion);
    render::PreviewOptions opts;
    opts.size = 64;
    opts.fps = c.motion.fps;
    opts.audio = wav;
    opts.occlusion_reference = model.v_template();
    render::WritePreviewVideo(*root_ / ("videos/" + c.spec.name + ".mp4"),
                              flame::SequenceVertices(model, c.motion, false), model.faces(), opts);
  }
  const auto r = RunCommand(kCli + " prep av --input " + (*root_ / "videos") + " --output " +
                            (*root_ / "cache") + " --face-size 32 --shard-clips 2 --quiet");
  ASSERT_TRUE(Succeeded(r));
}

void IndexAndArraysFollowTheContract() {
  const AvCache cache = AvCache::Open(Path("cache"));
  ASSERT_EQ(cache.clips().size(), 3u);
  EXPECT_EQ(cache.face_size(), 32);
  EXPECT_EQ(cache.n_mels(), 128);
  const Json& index = cache.index();
  EXPECT_EQ(index["baseline"], "speaker");
  EXPECT_EQ(index["crop"], "centre");
  EXPECT_EQ(index["shards"].size(), 2u);  // 3 clips, 2 per shard
  ASSERT_TRUE(index["speakers"].contains("Actor_01"));
  const double mu = index["speakers"]["Actor_01"]["log_f0_mean"].get<double>();
  const double sd = index["speakers"]["Actor_01"]["log_f0_std"].get<double>();
  EXPECT_GT(sd, 0.01);
  std::map<std::string, int64_t> emotion;
  double sum = 0, sum_sq = 0, count = 0;
  for (size_t i = 0; i < cache.clips().size(); ++i) {
    const AvClipInfo& info = cache.clips()[i];
    emotion[info.name] = info.emotion;
    EXPECT_EQ(info.speaker, "Actor_01");
    EXPECT_EQ(info.mel_frames, 4 * info.frames);
    const AvClip c = cache.Clip(static_cast<int64_t>(i));
    EXPECT_EQ(c.frames.sizes(), (at::IntArrayRef{info.frames, 32, 32, 3}));
    EXPECT_EQ(c.mel.sizes(), (at::IntArrayRef{4 * info.frames, 128}));
    // The saliency is |z(log F0)| against the speaker's baseline, 0 unvoiced.
    const at::Tensor f0 = c.f0.to(at::kDouble);
    const at::Tensor voiced = f0 > 0;
    const at::Tensor ref =
        at::where(voiced, ((at::log(at::clamp_min(f0, 1e-9)) - mu) / sd).abs(), at::zeros_like(f0));
    EXPECT_TRUE(at::allclose(c.saliency.to(at::kDouble), ref, 1e-4, 1e-4)) << info.name;
    EXPECT_GT(voiced.sum().item<int64_t>(), 20);
    const at::Tensor md = c.mel.to(at::kDouble);
    sum += md.sum().item<double>();
    sum_sq += (md * md).sum().item<double>();
    count += md.numel();
  }
  EXPECT_EQ(emotion[kClips[0]], 1);
  EXPECT_EQ(emotion[kClips[1]], 5);
  EXPECT_EQ(emotion[kClips[2]], 3);
  EXPECT_NEAR(cache.mel_mean(), sum / count, 1e-6);
  EXPECT_NEAR(cache.mel_std(), std::sqrt(sum_sq / count - std::pow(sum / count, 2)), 1e-5);
}

void SamplerWindowsAreDeterministicAndResumeBitExactly() {
  const AvCache cache = AvCache::Open(Path("cache"));
  AvWindowSampler a(cache, 16, 4, 7), b(cache, 16, 4, 7);
  const AvWindowBatch first = a.Next();
  EXPECT_EQ(first.mel.sizes(), (at::IntArrayRef{4, 64, 128}));
  EXPECT_EQ(first.saliency.sizes(), (at::IntArrayRef{4, 64}));
  EXPECT_EQ(first.frames.sizes(), (at::IntArrayRef{4, 16, 3, 32, 32}));
  EXPECT_EQ(first.frames.scalar_type(), at::kByte);
  EXPECT_EQ(first.emotion.sizes(), (at::IntArrayRef{4}));
  // Each window is the clip's own slice: frames t and mel rows 4 t .. 4 t + 3.
  for (int64_t k = 0; k < 4; ++k) {
    int64_t ci = 0;
    while (cache.clips()[ci].name != first.clips[k]) ++ci;
    const AvClip c = cache.Clip(ci);
    const int64_t s = first.starts[k];
    EXPECT_TRUE(first.frames[k].equal(c.frames.narrow(0, s, 16).permute({0, 3, 1, 2})));
    EXPECT_TRUE(first.mel[k].equal(c.mel.narrow(0, 4 * s, 64)));
    EXPECT_EQ(first.emotion[k].item<int64_t>(), cache.clips()[ci].emotion);
  }
  EXPECT_TRUE(first.mel.equal(b.Next().mel));
  const Json state = a.State();
  const AvWindowBatch second = a.Next(), third = a.Next();
  AvWindowSampler resumed(cache, 16, 4, 7);
  resumed.SetState(Json::parse(state.dump()));
  const AvWindowBatch r2 = resumed.Next(), r3 = resumed.Next();
  EXPECT_TRUE(r2.frames.equal(second.frames));
  EXPECT_TRUE(r2.saliency.equal(second.saliency));
  EXPECT_TRUE(r3.mel.equal(third.mel));
  EXPECT_EQ(r3.clips, third.clips);
  AvWindowSampler other(cache, 16, 4, 8);
  EXPECT_FALSE(other.Next().mel.equal(first.mel));
  // Two ranks of batch 2 draw what one rank of batch 4 draws.
  AvWindowSampler r0(cache, 16, 2, 7, 0, 2), r1(cache, 16, 2, 7, 1, 2);
  const AvWindowBatch x0 = r0.Next(), x1 = r1.Next();
  EXPECT_EQ(x0.clips[0], first.clips[0]);
  EXPECT_EQ(x1.clips[0], first.clips[1]);
  EXPECT_EQ(x0.clips[1], first.clips[2]);
  EXPECT_TRUE(x1.mel[1].equal(first.mel[3]));
}

void ShortClipsAreSkippedByTheSamplerAndNoneFittingIsAnError() {
  const AvCache cache = AvCache::Open(Path("cache"));
  int64_t shortest = 1 << 30, longest = 0;
  for (const auto& c : cache.clips()) {
    shortest = std::min(shortest, c.frames);
    longest = std::max(longest, c.frames);
  }
  ASSERT_LT(shortest, longest);
  AvWindowSampler s(cache, shortest + 1, 2, 0);
  EXPECT_FALSE(s.too_short().empty());
  EXPECT_EQ(s.usable().size() + s.too_short().size(), cache.clips().size());
  for (int i = 0; i < 3; ++i)
    for (const auto& name : s.Next().clips)
      EXPECT_EQ(std::count(s.too_short().begin(), s.too_short().end(), name), 0);
  try {
    AvWindowSampler none(cache, longest + 1, 2, 0);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(Path("cache")), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(std::to_string(longest + 1)), std::string::npos);
  }
}

void ResumeReusesFinishedShards() {
  const std::string shard = Path("cache/shards/shard_00000.npz");
  const auto before = fs::last_write_time(shard);
  const std::string bytes = io::ReadFile(shard);
  const auto r = RunCommand(kCli + " prep av --input " + Path("videos") + " --output " +
                            Path("cache") + " --face-size 32 --shard-clips 2 --quiet");
  ASSERT_TRUE(Succeeded(r));
  EXPECT_NE(r.output.find("0 shard(s) written, 2 reused"), std::string::npos) << r.output;
  EXPECT_EQ(fs::last_write_time(shard), before);
  EXPECT_EQ(io::ReadFile(shard), bytes);
  // Other settings on the same cache are refused, naming the key.
  AvPrepConfig other;
  other.video.face_size = 48;
  other.shard_clips = 2;
  try {
    WriteAvCache(Path("videos"), Path("cache"), other);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("video.face_size"), std::string::npos) << e.what();
  }
  EXPECT_EQ(io::ReadFile(shard), bytes);
  // A run killed after its first shard: the rest is written, the first reused.
  const std::string partial = Path("partial");
  fs::copy(Path("cache"), partial, fs::copy_options::recursive);
  for (const char* f : {"index.json", "shards/shard_00001.npz", "shards/shard_00001.json"})
    fs::remove(partial + "/" + f);
  AvPrepConfig same;
  same.video.face_size = 32;
  same.shard_clips = 2;
  const AvPrepSummary s = WriteAvCache(Path("videos"), partial, same);
  EXPECT_EQ(s.shards_reused, 1);
  EXPECT_EQ(s.shards_written, 1);
  EXPECT_EQ(io::ReadFile(partial + "/index.json"), io::ReadFile(Path("cache/index.json")));
  EXPECT_EQ(io::ReadFile(partial + "/shards/shard_00001.npz"),
            io::ReadFile(Path("cache/shards/shard_00001.npz")));
}

void BadInputsAreReportedAndSkipped() {
  // A folder with one good clip, a video without any audio, and a file with
  // no decodable frames.
  const std::string in = Path("bad_in");
  io::MakeDirs(in);
  for (const char* ext : {".mp4", ".wav"})
    fs::copy_file(Path("videos/" + kClips[0] + ext), in + "/" + kClips[0] + ext);
  ASSERT_TRUE(Succeeded(RunCommand("ffmpeg -nostdin -loglevel error -y -i " +
                                   Path("videos/" + kClips[1] + ".mp4") + " -an -c:v copy " + in +
                                   "/silent.mp4")));
  std::ofstream(in + "/junk.mp4") << std::string(4096, 'j');
  AvPrepConfig config;
  config.video.face_size = 32;
  const AvPrepSummary summary = WriteAvCache(in, Path("bad_cache"), config);
  EXPECT_EQ(summary.clips, 1);
  EXPECT_EQ(summary.skipped, 2);
  const AvCache cache = AvCache::Open(Path("bad_cache"));
  ASSERT_EQ(cache.clips().size(), 1u);
  EXPECT_EQ(cache.index()["baseline"], "clip");  // junk.mp4 and silent.mp4 name no speaker
  std::map<std::string, std::string> reasons;
  for (const auto& s : cache.index()["skipped"]) reasons[s["file"]] = s["reason"];
  ASSERT_EQ(reasons.size(), 2u);
  EXPECT_NE(reasons["silent.mp4"].find("no audio track"), std::string::npos)
      << reasons["silent.mp4"];
  EXPECT_NE(reasons["junk.mp4"].find("junk.mp4"), std::string::npos) << reasons["junk.mp4"];
  // Nothing else was written beside the cache's own files.
  for (const auto& e : fs::recursive_directory_iterator(Path("bad_cache"))) {
    const std::string n = e.path().filename().string();
    EXPECT_TRUE(n == "prep.json" || n == "index.json" || n == "shards" || n.rfind("shard_", 0) == 0)
        << n;
    EXPECT_EQ(n.find(".tmp"), std::string::npos) << n;
  }
  // Only bad clips: an error, and no index.
  const std::string only_bad = Path("only_bad");
  io::MakeDirs(only_bad);
  fs::copy_file(in + "/junk.mp4", only_bad + "/junk.mp4");
  const auto none =
      RunCommand(kCli + " prep av --input " + only_bad + " --output " + Path("none_cache"));
  EXPECT_FALSE(none.ok());
  EXPECT_FALSE(fs::exists(Path("none_cache/index.json")));
}

void RefusesAnOutputFolderThatIsNotACache() {
  const std::string out = Path("not_a_cache");
  io::MakeDirs(out);
  std::ofstream(out + "/notes.txt") << "mine";
  try {
    WriteAvCache(Path("videos"), out, AvPrepConfig{});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not an ethead audio-visual cache"), std::string::npos)
        << e.what();
  }
  std::vector<std::string> left;
  for (const auto& e : fs::directory_iterator(out)) left.push_back(e.path().filename().string());
  EXPECT_EQ(left, std::vector<std::string>{"notes.txt"});
  EXPECT_EQ(io::ReadFile(out + "/notes.txt"), "mine");
}

void CorruptOrTruncatedShardsAreClearErrors() {
  const std::string dir = Path("corrupt");
  fs::copy(Path("cache"), dir, fs::copy_options::recursive);
  const std::string shard = dir + "/shards/shard_00001.npz";
  {
    // Flip bytes inside the frames of the shard's one clip (size kept).
    std::fstream f(shard, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(fs::file_size(shard) / 4));
    f.write("CORRUPTCORRUPT", 14);
  }
  const AvCache cache = AvCache::Open(dir);
  int64_t in_shard = -1;
  for (size_t i = 0; i < cache.clips().size(); ++i)
    if (cache.clips()[i].shard == "shards/shard_00001.npz") in_shard = static_cast<int64_t>(i);
  ASSERT_GE(in_shard, 0);
  try {
    cache.Clip(in_shard);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(shard), std::string::npos) << msg;
    EXPECT_NE(msg.find(cache.clips()[in_shard].name + "/"), std::string::npos) << msg;
  }
  fs::resize_file(shard, fs::file_size(shard) - 100);
  try {
    AvCache::Open(dir);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  fs::remove(shard);
  EXPECT_THROW(AvCache::Open(dir), Error);
  EXPECT_THROW(AvCache::Open(Path("videos")), Error);  // no index.json
}

// The rendered video carries the corpus's motion: frame-to-frame change of
// the face crop follows the speed of the FLAME mesh.
void VideoMotionFollowsTheMeshMotion() {
  const flame::FlameModel model =
      flame::FlameModel::FromArrays(flame::MakeSyntheticFlame(0).model, "synthetic FLAME");
  const AvCache cache = AvCache::Open(Path("cache"));
  double mean_r = 0;
  for (size_t i = 0; i < cache.clips().size(); ++i) {
    const AvClipInfo& info = cache.clips()[i];
    const flame::FlameSequence seq = flame::ReadFlameSequence(Path("motion/" + info.name + ".npz"));
    const at::Tensor v = flame::SequenceVertices(model, seq, false);  // (T, V, 3)
    const int64_t t = std::min<int64_t>(v.size(0), info.frames);
    const at::Tensor speed =
        (v.narrow(0, 1, t - 1) - v.narrow(0, 0, t - 1)).norm(2, -1).mean(-1).to(at::kDouble);
    const at::Tensor f = cache.Clip(static_cast<int64_t>(i)).frames.narrow(0, 0, t).to(at::kDouble);
    const at::Tensor diff = (f.narrow(0, 1, t - 1) - f.narrow(0, 0, t - 1)).abs().mean({1, 2, 3});
    const at::Tensor a = speed - speed.mean(), b = diff - diff.mean();
    const double r = ((a * b).sum() / (a.norm() * b.norm())).item<double>();
    EXPECT_GT(r, 0.3) << info.name;
    mean_r += r / static_cast<double>(cache.clips().size());
    ::testing::Test::RecordProperty("motion_correlation_" + std::to_string(i), std::to_string(r));
  }
  EXPECT_GT(mean_r, 0.5);
}

TEST(AvCache, SyntheticVideosThroughPrepAvToTheSampler) {
  BuildCorpusAndCache();
  if (::testing::Test::HasFatalFailure()) return;
  {
    SCOPED_TRACE("IndexAndArraysFollowTheContract");
    IndexAndArraysFollowTheContract();
  }
  {
    SCOPED_TRACE("SamplerWindowsAreDeterministicAndResumeBitExactly");
    SamplerWindowsAreDeterministicAndResumeBitExactly();
  }
  {
    SCOPED_TRACE("ShortClipsAreSkippedByTheSamplerAndNoneFittingIsAnError");
    ShortClipsAreSkippedByTheSamplerAndNoneFittingIsAnError();
  }
  {
    SCOPED_TRACE("ResumeReusesFinishedShards");
    ResumeReusesFinishedShards();
  }
  {
    SCOPED_TRACE("BadInputsAreReportedAndSkipped");
    BadInputsAreReportedAndSkipped();
  }
  {
    SCOPED_TRACE("RefusesAnOutputFolderThatIsNotACache");
    RefusesAnOutputFolderThatIsNotACache();
  }
  {
    SCOPED_TRACE("CorruptOrTruncatedShardsAreClearErrors");
    CorruptOrTruncatedShardsAreClearErrors();
  }
  {
    SCOPED_TRACE("VideoMotionFollowsTheMeshMotion");
    VideoMotionFollowsTheMeshMotion();
  }
  root.reset();
}

}  // namespace
// An index whose "format" is not a string (fuzz_av_cache's CI finding:
// nlohmann's type_error escaped Json::value).
TEST(AvCache, IndexFormatOfAnotherTypeIsAnError) {
  ethead::testing::TempDir tmp;
  const std::string dir = tmp.Path("c");
  fs::create_directories(dir);
  io::WriteFileAtomic(dir + "/index.json", "{\"format\": 5}");
  try {
    AvCache::Open(dir);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(dir + "/index.json"), std::string::npos) << msg;
    EXPECT_NE(msg.find("format must be"), std::string::npos) << msg;
  }
}

}  // namespace ethead::av
