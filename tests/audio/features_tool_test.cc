// `ethead features` end to end: outputs of one file, the config chain, every
// bad-input case (clear message naming the file, non-zero exit) and folder
// mode, where bad files are reported and skipped while the others complete.
#include <ATen/core/Tensor.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "ethead/audio/decode.h"
#include "ethead/audio/features.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::audio {
namespace {
namespace fs = std::filesystem;
using ethead::testing::CommandResult;
using ethead::testing::RunCommand;
using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

CommandResult RunFeatures(const std::string& args) {
  return RunCommand(std::string(ETHEAD_TOOL) + " features " + args);
}

Json Tone(const std::string& path, int rate, int channels, double freq,
          const std::string& format = "WAV", const std::string& subtype = "PCM_16") {
  return {{"path", path},
          {"rate", rate},
          {"channels", channels},
          {"seconds", 1.0},
          {"format", format},
          {"subtype", subtype},
          {"freqs", std::vector<double>(channels, freq)},
          {"amps", std::vector<double>(channels, 0.5)}};
}

Json Special(const std::string& path, const std::string& special) {
  Json j = Tone(path, 16000, 1, 100.0, "WAV", "FLOAT");
  j["special"] = special;
  return j;
}

void WriteAudio(const TempDir& dir, const Json& list) {
  std::ofstream(dir / "spec.json") << list.dump();
  ASSERT_TRUE(Succeeded(RunPython("audio/write_audio.py", dir / "spec.json")));
}

TEST(FeaturesTool, OneFile) {
  TempDir dir;
  WriteAudio(dir, Json::array({Tone(dir / "tone.wav", 44100, 2, 200.0)}));
  CommandResult r = RunFeatures("--input " + dir / "tone.wav" + " --output " + dir / "tone.npz");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const io::TensorMap npz = io::ReadNpz(dir / "tone.npz");
  const int64_t frames = 1 + 16000 / 160;
  ASSERT_EQ(npz.at("mel").sizes(), (std::vector<int64_t>{frames, 128}));
  for (const char* k : {"f0", "voicing", "saliency"})
    ASSERT_EQ(npz.at(k).sizes(), (std::vector<int64_t>{frames})) << k;
  EXPECT_DOUBLE_EQ(npz.at("frame_rate").item<double>(), 100.0);
  const float* f0 = npz.at("f0").data_ptr<float>();
  EXPECT_NEAR(f0[frames / 2], 200.0, 0.5);
  // The tool's Mel equals the library's on the decoded signal (FFTW_ESTIMATE
  // plans are the same in every process, so bit for bit).
  const Features direct = FeatureExtractor(FeatureConfig{}).ComputeFile(dir / "tone.wav");
  const float* mel = npz.at("mel").data_ptr<float>();
  for (size_t i = 0; i < direct.mel.data.size(); ++i) ASSERT_EQ(mel[i], direct.mel.data[i]);

  // --config overrides key by key, --set after it; the output may be a folder.
  std::ofstream(dir / "cfg.json") << R"({"mel": {"n_mels": 80}, "f0": {"max_hz": 400.0}})";
  fs::create_directories(dir / "outdir");
  r = RunFeatures("--input " + dir / "tone.wav" + " --output " + dir / "outdir" + " --config " +
                  dir / "cfg.json" + " --set mel.f_max=7000");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(io::ReadNpz(dir / "outdir/tone.npz").at("mel").size(1), 80);
}

TEST(FeaturesTool, BadInputs) {
  TempDir dir;
  Json truncated = Tone(dir / "cut.flac", 22050, 1, 300.0, "FLAC", "PCM_16");
  truncated["special"] = "truncate";
  WriteAudio(dir, Json::array({Special(dir / "empty.wav", "empty"), Special(dir / "nan.wav", "nan"),
                               Special(dir / "text.wav", "text"), truncated}));
  struct BadCase {
    std::string file, message;
  };
  const std::vector<BadCase> cases = {
      {dir / "missing.wav", "does not exist"},
      {dir / "text.wav", "unsupported or unreadable audio format"},
      {dir / "empty.wav", "empty audio"},
      {dir / "nan.wav", "non-finite sample"},
      {dir / "cut.flac", "truncated or corrupt file"},
  };
  for (const auto& c : cases) {
    const CommandResult r = RunFeatures("--input " + c.file + " --output " + dir / "out.npz");
    EXPECT_NE(r.exit_code, 0) << c.file;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << r.output;
    EXPECT_NE(r.output.find(c.file), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(dir / "out.npz"));
  }
  // A bad configuration stops the tool before any file is read.
  WriteAudio(dir, Json::array({Tone(dir / "tone.wav", 16000, 1, 150.0)}));
  const CommandResult r = RunFeatures("--input " + dir / "tone.wav" + " --output " +
                                      dir / "out.npz" + " --set mel.n_fftt=256");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("unknown config key 'mel.n_fftt'"), std::string::npos) << r.output;
}

// The same configuration chain the tool runs, in process.
TEST(FeaturesTool, BadConfigurations) {
  TempDir dir;
  std::ofstream(dir / "typo.json") << R"({"f0": {"max_hz": "high"}})";
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"mel.n_fft=0"}, "mel.n_fft"},
      {{"mel.norm=area"}, "mel.norm"},
      {{"mel.center=false"}, "mel.center"},
      {{"f0.hop_length=80"}, "f0.hop_length"},
      {{"f0.max_hz=9000"}, "f0.max_hz"},
      {{"saliency.stats_file=" + dir / "none.json"}, "none.json"},
  };
  for (const auto& [sets, message] : cases) {
    try {
      FeatureExtractor(ResolveConfig<FeatureConfig>("", sets));
      ADD_FAILURE() << sets[0] << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(message), std::string::npos) << e.what();
    }
  }
  try {
    ResolveConfig<FeatureConfig>(dir / "typo.json", {});
    ADD_FAILURE() << "a string for f0.max_hz accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("f0.max_hz"), std::string::npos) << e.what();
  }
}

TEST(FeaturesTool, FolderSkipsBadFiles) {
  TempDir dir;
  fs::create_directories(dir / "in/sub/deeper");
  WriteAudio(dir, Json::array({Tone(dir / "in/a.wav", 22050, 1, 180.0),
                               Tone(dir / "in/sub/b.flac", 48000, 2, 220.0, "FLAC", "PCM_24"),
                               Tone(dir / "in/sub/deeper/c.ogg", 44100, 1, 300.0, "OGG", "VORBIS"),
                               Special(dir / "in/bad.wav", "text"),
                               Special(dir / "in/sub/empty.wav", "empty"),
                               Special(dir / "in/sub/nan.wav", "nan")}));
  std::ofstream(dir / "in/notes.txt") << "not audio, not an audio extension either\n";
  const CommandResult r = RunFeatures("--input " + dir / "in" + " --output " + dir / "out");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  for (const char* ok : {"out/a.npz", "out/sub/b.npz", "out/sub/deeper/c.npz"})
    EXPECT_TRUE(fs::exists(dir / ok)) << ok << "\n" << r.output;
  for (const char* bad : {"out/bad.npz", "out/sub/empty.npz", "out/sub/nan.npz", "out/notes.npz"})
    EXPECT_FALSE(fs::exists(dir / bad)) << bad;
  EXPECT_NE(r.output.find("3 of 6 file(s) failed"), std::string::npos) << r.output;
  for (const char* bad : {"in/bad.wav", "in/sub/empty.wav", "in/sub/nan.wav"})
    EXPECT_NE(r.output.find(dir / bad), std::string::npos) << bad << "\n" << r.output;
  const io::TensorMap c = io::ReadNpz(dir / "out/sub/deeper/c.npz");
  EXPECT_NEAR(c.at("f0").data_ptr<float>()[50], 300.0, 1.5);
}

TEST(FeaturesTool, SpeakerStatisticsFile) {
  TempDir dir;
  WriteAudio(dir, Json::array({Tone(dir / "tone.wav", 16000, 1, 150.0)}));
  SaveLogF0Stats(dir / "speaker.json", LogF0Stats{std::log(120.0), 0.25, 1000});
  FeatureConfig config;
  config.saliency.stats_file = dir / "speaker.json";
  const Features f = FeatureExtractor(config).ComputeFile(dir / "tone.wav");
  // |log(150 / 120)| / 0.25 on the voiced frames of a steady 150 Hz tone.
  const double expected = std::log(150.0 / 120.0) / 0.25;
  int voiced = 0;
  for (size_t t = 0; t < f.f0.size(); ++t) {
    if (f.f0[t] > 0) {
      ++voiced;
      EXPECT_NEAR(f.saliency[t], std::abs(std::log(f.f0[t] / 120.0)) / 0.25, 1e-5);
      EXPECT_NEAR(f.saliency[t], expected, 0.01);
    } else {
      EXPECT_EQ(f.saliency[t], 0.0f);
    }
  }
  EXPECT_GT(voiced, 90);
}

TEST(FeaturesTool, ShippedDefaultsMatchTheStructs) {
  const Json shipped = LoadJsonFile(std::string(ETHEAD_SOURCE_DIR) + "/configs/features.json");
  EXPECT_EQ(shipped, ToJson(FeatureConfig{})) << shipped.dump(2);
  const Json mel_defaults = Json::parse(
      R"({"sample_rate":16000,"n_fft":512,"win_length":400,"hop_length":160,"window":"hann","center":true,"pad_mode":"reflect","power":2.0,"n_mels":128,"f_min":0.0,"f_max":8000.0,"mel_scale":"htk","norm":null,"log_offset":1e-6})");
  EXPECT_EQ(shipped["mel"], mel_defaults);
}

}  // namespace
}  // namespace ethead::audio
