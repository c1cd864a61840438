// The synthetic corpus: determinism, the file layout and formats, the
// documented ranges, RAVDESS names and split, and the relations that
// docs/synthetic-corpus.md promises (lips follow phonemes, not loudness;
// brows and head motion follow emotion and speaker). The corpus is read back
// from disk with the project's readers; loudness is measured here from the
// WAV samples, independently of the generator.
#include "ethead/synth/synthetic_corpus.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "common/test_util.h"
#include "ethead/audio/decode.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/data/protocols.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/file_util.h"

namespace ethead::synth {
namespace {

namespace fs = std::filesystem;
using ethead::testing::TempDir;

// The ranges docs/synthetic-corpus.md states.
constexpr double kJawOpenMax = 0.4, kJawSide = 0.03, kExpAbs = 3.0, kNeckAbs = 0.4, kShapeAbs = 2.5;

struct Clip {
  std::string name;
  int actor = 0, emotion = 0, intensity = 0, statement = 0, sentence = 0;
  std::vector<float> audio;
  flame::FlameSequence seq;
  std::vector<PhonemeSegment> phonemes;
};

std::vector<PhonemeSegment> ReadTsv(const std::string& path) {
  std::istringstream in(io::ReadFile(path));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "phoneme\tstart_s\tend_s\tviseme");
  std::vector<PhonemeSegment> out;
  while (std::getline(in, line)) {
    std::istringstream f(line);
    PhonemeSegment p;
    std::string cls;
    f >> p.phoneme >> p.start >> p.end >> cls;
    out.push_back(p);
  }
  return out;
}

// One corpus of two speakers and four sentences (120 clips), shared by the tests.
class Corpus : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    config_.speakers = 2;
    config_.sentences = 4;
    config_.seed = 7;
    config_.threads = 2;
    WriteSyntheticCorpus(dir_->Path("a"), config_);
    manifest_ = LoadJsonFile(dir_->Path("a/manifest.json"));
    for (const Json& c : manifest_["clips"]) {
      Clip clip;
      clip.name = c["name"];
      clip.actor = c["actor"];
      const data::RavdessName r = data::ParseRavdessName(clip.name);
      clip.emotion = r.emotion;
      clip.intensity = r.intensity;
      clip.statement = r.statement;
      clip.sentence = c["sentence"];
      AudioFileInfo info;
      clip.audio = audio::LoadAudio(dir_->Path("a/" + c["wav"].get<std::string>()), 16000, &info);
      EXPECT_EQ(info.sample_rate, 16000);
      EXPECT_EQ(info.channels, 1);
      clip.seq = flame::ReadFlameSequence(dir_->Path("a/" + c["npz"].get<std::string>()));
      clip.phonemes = ReadTsv(dir_->Path("a/" + c["annotation"].get<std::string>()));
      clips_.push_back(std::move(clip));
    }
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
    clips_.clear();
  }
  using AudioFileInfo = audio::AudioFileInfo;

  static TempDir* dir_;
  static SyntheticCorpusConfig config_;
  static Json manifest_;
  static std::vector<Clip> clips_;
};
TempDir* Corpus::dir_ = nullptr;
SyntheticCorpusConfig Corpus::config_;
Json Corpus::manifest_;
std::vector<Clip> Corpus::clips_;

// Every file under `root`, relative path -> bytes.
std::map<std::string, std::string> Files(const std::string& root) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file())
      out[fs::relative(e.path(), root).string()] = io::ReadFile(e.path().string());
  return out;
}

TEST_F(Corpus, SameSeedGivesByteIdenticalFilesWhateverTheThreads) {
  // Speaker 01 alone, on one thread: a speaker's clips depend only on the
  // seed and that speaker's own clips, so they must match the two-speaker run.
  SyntheticCorpusConfig c = config_;
  c.threads = 1;
  c.speakers = 1;
  WriteSyntheticCorpus(dir_->Path("b"), c);
  const auto a = Files(dir_->Path("a")), b = Files(dir_->Path("b"));
  // (wav, npz, tsv) per clip + manifest + FLAME model, regions + the .ethead-output marker
  EXPECT_EQ(a.size(), 120u * 3 + 4);
  ASSERT_EQ(b.size(), 60u * 3 + 4);
  for (const auto& [path, bytes] : b) {
    if (path == "manifest.json") continue;  // lists the other speaker too
    auto it = a.find(path);
    ASSERT_NE(it, a.end()) << path;
    EXPECT_TRUE(bytes == it->second) << path << " differs between two runs of one seed";
  }
  // Another seed changes the motion and the speakers.
  ClipSpec spec = PlanCorpus(c)[17];
  const auto x = GenerateClips({spec}, 7), y = GenerateClips({spec}, 8);
  EXPECT_FALSE(at::equal(x[0].motion.neck, y[0].motion.neck));
  EXPECT_FALSE(at::equal(x[0].motion.shape, y[0].motion.shape));
}

TEST_F(Corpus, LayoutNamesAndRavdessGrid) {
  ASSERT_EQ(clips_.size(), 120u);
  std::set<std::string> names;
  for (const Clip& c : clips_) {
    names.insert(c.name);
    EXPECT_TRUE(
        fs::exists(dir_->Path("a/Actor_0" + std::to_string(c.actor) + "/" + c.name + ".wav")));
    // Neutral has normal intensity only, as in RAVDESS.
    if (c.emotion == 1) EXPECT_EQ(c.intensity, 1) << c.name;
  }
  EXPECT_EQ(names.size(), 120u);
  EXPECT_EQ(manifest_["speakers"].size(), 2u);
  EXPECT_EQ(manifest_["speakers"][0]["gender"], "male");
  EXPECT_EQ(manifest_["speakers"][1]["gender"], "female");
  EXPECT_TRUE(fs::exists(dir_->Path("a/flame/model.npz")));
  EXPECT_FALSE(manifest_["config"].contains("threads"));
}

TEST_F(Corpus, LengthsAndRanges) {
  for (const Clip& c : clips_) {
    const double duration = c.audio.size() / 16000.0;
    EXPECT_GE(duration, 1.5) << c.name;
    EXPECT_LE(duration, 4.0) << c.name;
    EXPECT_EQ(c.seq.frames(), std::llround(duration * 25)) << c.name;
    EXPECT_EQ(c.seq.fps, 25.0);
    EXPECT_GE(c.seq.jaw.select(1, 0).min().item<float>(), 0.0f) << c.name;
    EXPECT_LE(c.seq.jaw.select(1, 0).max().item<float>(), kJawOpenMax) << c.name;
    EXPECT_LE(c.seq.jaw.slice(1, 1).abs().max().item<float>(), kJawSide) << c.name;
    EXPECT_LE(c.seq.exp.abs().max().item<float>(), kExpAbs) << c.name;
    EXPECT_LE(c.seq.neck.abs().max().item<float>(), kNeckAbs) << c.name;
    EXPECT_LE(c.seq.shape.abs().max().item<float>(), kShapeAbs) << c.name;
    // Coefficients beyond the first twenty are unused.
    EXPECT_EQ(c.seq.exp.slice(1, 20).abs().max().item<float>(), 0.0f) << c.name;
    // The timeline covers the clip without gaps.
    ASSERT_FALSE(c.phonemes.empty());
    EXPECT_NEAR(c.phonemes.front().start, 0.0, 1e-6);
    EXPECT_NEAR(c.phonemes.back().end, duration, 1e-5);
    for (size_t k = 1; k < c.phonemes.size(); ++k)
      EXPECT_NEAR(c.phonemes[k].start, c.phonemes[k - 1].end, 1e-5) << c.name;
  }
}

TEST_F(Corpus, RavdessSplitRunsAndHoldsOutUtterances) {
  std::vector<std::string> paths;
  for (const Json& c : manifest_["clips"]) paths.push_back(c["npz"]);
  data::RavdessSplitConfig sc;
  sc.validation_actor = 1;
  sc.test_actors = {2};
  const data::Split s = data::SplitRavdess(paths, sc);
  // Held-out actors keep statement 01 for training: 30 clips each.
  EXPECT_EQ(s.train.size(), 60u);
  EXPECT_EQ(s.validation.size(), 30u);
  EXPECT_EQ(s.test.size(), 30u);
  // Statement 02 speaks other sentences than statement 01: unseen utterances.
  std::set<int> train_sentences, test_sentences;
  for (const Clip& c : clips_)
    (c.statement == 1 ? train_sentences : test_sentences).insert(c.sentence);
  for (int k : test_sentences) EXPECT_EQ(train_sentences.count(k), 0u) << k;
  EXPECT_EQ(train_sentences.size() + test_sentences.size(), 4u);
}

// RMS level in dB of the 40 ms around time t.
double LevelDb(const std::vector<float>& x, double t) {
  const int64_t c = std::llround(t * 16000), h = 320;
  double s = 0;
  int64_t n = 0;
  for (int64_t i = std::max<int64_t>(0, c - h); i < std::min<int64_t>(x.size(), c + h); ++i)
    s += double(x[i]) * x[i], ++n;
  return 10 * std::log10(std::max(s / std::max<int64_t>(n, 1), 1e-12));
}

TEST_F(Corpus, ClosuresAndOpenVowelsOfEqualLoudnessHaveDifferentJaws) {
  struct Frame {
    double db, jaw;
  };
  std::vector<Frame> closures, vowels;
  const std::set<std::string> bilabial = {"m", "b", "p"};
  // Open monophthongs (espeak's a# is the reduced vowel of "a", not open).
  const std::set<std::string> open = {"a", "aa", "A:", "A@", "0"};
  for (const Clip& c : clips_) {
    const auto jaw = c.seq.jaw.select(1, 0);
    for (const PhonemeSegment& p : c.phonemes) {
      const bool is_closure = bilabial.count(p.phoneme) > 0, is_open = open.count(p.phoneme) > 0;
      if (!is_closure && !is_open) continue;
      // Closures anywhere inside, vowels in their middle half (away from the neighbours).
      const double q = is_open ? 0.25 * (p.end - p.start) : 0.0;
      for (int64_t n = std::llround(std::ceil((p.start + q) * 25)); n / 25.0 <= p.end - q; ++n) {
        if (n >= c.seq.frames()) break;
        Frame f{LevelDb(c.audio, n / 25.0), jaw[n].item<double>()};
        if (f.db < -60) continue;  // the silent part of a stop
        (is_closure ? closures : vowels).push_back(f);
      }
    }
  }
  ASSERT_GT(closures.size(), 50u);
  ASSERT_GT(vowels.size(), 200u);
  // Pairs within 1 dB of each other: the lips must still differ clearly.
  int64_t pairs = 0, separated = 0;
  double sum = 0;
  for (const Frame& a : closures)
    for (const Frame& b : vowels)
      if (std::abs(a.db - b.db) < 1.0) {
        ++pairs;
        sum += b.jaw - a.jaw;
        separated += b.jaw - a.jaw > 0.02;
      }
  ASSERT_GT(pairs, 1000) << "too few closure/vowel frames of equal loudness to compare";
  EXPECT_GT(sum / pairs, 0.07) << "mean jaw opening difference (rad) at equal loudness";
  EXPECT_GT(double(separated) / pairs, 0.9) << "share of equal-loudness pairs with the vowel's "
                                               "jaw over 0.02 rad wider";
}

double MeanOver(const std::vector<Clip>& clips, const std::function<bool(const Clip&)>& pick,
                const std::function<double(const Clip&)>& value) {
  double s = 0;
  int n = 0;
  for (const Clip& c : clips)
    if (pick(c)) s += value(c), ++n;
  EXPECT_GT(n, 0);
  return s / n;
}

TEST_F(Corpus, BrowsFollowTheEmotion) {
  auto brow = [](const Clip& c) { return c.seq.exp.select(1, 2).mean().item<double>(); };
  auto frown = [](const Clip& c) { return c.seq.exp.select(1, 4).mean().item<double>(); };
  auto is = [](int e, int i) {
    return [e, i](const Clip& c) { return c.emotion == e && c.intensity == i; };
  };
  const double neutral_brow = MeanOver(clips_, is(1, 1), brow);
  // The documented offsets: surprised raises by 1.3 (x1.6 when strong), angry frowns by 1.5.
  EXPECT_GT(MeanOver(clips_, is(8, 1), brow) - neutral_brow, 1.0);
  EXPECT_GT(MeanOver(clips_, is(8, 2), brow), MeanOver(clips_, is(8, 1), brow) + 0.5);
  EXPECT_GT(MeanOver(clips_, is(5, 1), frown) - MeanOver(clips_, is(1, 1), frown), 1.2);
  EXPECT_LT(MeanOver(clips_, is(5, 1), brow), neutral_brow);
}

// Mean over axes of the standard deviation of the head rotation over time.
double HeadMotion(const Clip& c) { return c.seq.neck.std(0).mean().item<double>(); }

TEST_F(Corpus, HeadMotionFollowsEmotionAndSpeaker) {
  auto emotion = [](int e) { return [e](const Clip& c) { return c.emotion == e; }; };
  // Head gain: angry 1.5, sad 0.4.
  EXPECT_GT(MeanOver(clips_, emotion(5), HeadMotion),
            2.0 * MeanOver(clips_, emotion(4), HeadMotion));
  // Speakers: their style amplitudes (manifest) order their head motion.
  const double style1 = manifest_["speakers"][0]["head_style"];
  const double style2 = manifest_["speakers"][1]["head_style"];
  ASSERT_GT(std::max(style1, style2) / std::min(style1, style2), 1.5);
  const double m1 = MeanOver(
      clips_, [](const Clip& c) { return c.actor == 1; }, HeadMotion);
  const double m2 = MeanOver(
      clips_, [](const Clip& c) { return c.actor == 2; }, HeadMotion);
  EXPECT_EQ(style1 < style2, m1 < m2);
  EXPECT_GT(std::max(m1, m2) / std::min(m1, m2), 1.4);
  // And each speaker has its own shape.
  const Clip* a = nullptr;
  const Clip* b = nullptr;
  for (const Clip& c : clips_) (c.actor == 1 ? a : b) = &c;
  EXPECT_GT((a->seq.shape - b->seq.shape).abs().max().item<float>(), 0.3f);
}

TEST(SyntheticCorpus, RefusesToReplaceAFolderThatIsNotACorpus) {
  TempDir dir;
  io::WriteFileAtomic(dir / "out/precious.txt", "keep me");
  SyntheticCorpusConfig c;
  c.speakers = 1;
  c.sentences = 2;
  try {
    WriteSyntheticCorpus(dir / "out", c);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not written by ethead (no manifest.json"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(io::ReadFile(dir / "out/precious.txt"), "keep me");
}

TEST(SyntheticCorpus, ConfigErrorsNameTheField) {
  SyntheticCorpusConfig c;
  c.speakers = 25;
  EXPECT_THROW(c.Validate(), Error);
  c.speakers = 2;
  c.sentences = 1;
  try {
    c.Validate();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sentences"), std::string::npos);
  }
  SyntheticCorpusConfig v;
  v.video = true;
  EXPECT_THROW(WriteSyntheticCorpus("/nonexistent/never", v), Error);
}

}  // namespace
}  // namespace ethead::synth
