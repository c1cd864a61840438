// `ethead train-latent` end to end on the tiny configuration: a random tiny
// MASE export as the frozen speech encoder, clips of tests/train/make_clips.py
// (jaw and expression follow the loudness, the head nods). The contrastive
// loss falls (both InfoNCE terms); a run killed with
// -9 and resumed ends with the same weights, optimiser and log bit for bit as
// an uninterrupted run; LatentSpace::Load reads the run; `ethead eval
// --latent` adds the speech–motion consistency; bad input (another encoder on
// resume, an encoder of another width, a folder without clips) is an error
// naming the file and the key, before the run folder is touched.
#include <ATen/ATen.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "common/data_parallel.h"
#include "common/test_util.h"
#include "ethead/core/config.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/file_util.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"

namespace ethead::latent {
namespace {

namespace fs = std::filesystem;
using ethead::testing::JoinArgs;
using ethead::testing::KillWhen;
using ethead::testing::LogRecords;
using ethead::testing::MeanOf;
using ethead::testing::RunCommand;
using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kCli = ETHEAD_CLI;
constexpr int64_t kSteps = 60;

std::vector<std::string> Args(const TempDir& root, const std::string& run, bool resume,
                              const std::string& encoder = "enc") {
  std::vector<std::string> a = {kCli,           "train-latent", "--encoder",
                                root / encoder, "--data",       root / "data",
                                "--output",     root / run,     "--quiet"};
  if (resume) {
    a.push_back("--resume");
  } else {
    for (const char* s :
         {"train.device=cpu", "train.batch=16", "train.log_every=1", "train.checkpoint_every=10",
          "train.keep_checkpoints=2", "train.optimizer.warmup_steps=5"})
      a.insert(a.end(), {"--set", s});
    a.insert(a.end(), {"--set", "train.steps=" + std::to_string(kSteps), "--config",
                       SourcePath("configs/latent_tiny.json")});
  }
  return a;
}

void MakeEncoders(const TempDir& root) {
  mase::MaseConfig c = mase::LoadMaseModelConfig(SourcePath("configs/mase_tiny.json"));
  torch::manual_seed(1);
  mase::SpeechEncoder(c).Save(root / "enc");
  torch::manual_seed(2);
  mase::SpeechEncoder(c).Save(root / "enc2");
  c.width = 48;
  mase::SpeechEncoder(c).Save(root / "wide");
}

// One TEST: the clips and encoders are built once.
TEST(TrainLatentTest, LearnsResumesBitForBitAndRefusesBadInput) {
  TempDir root;
  MakeEncoders(root);
  ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", root / "data" + " 12 5 2.0 3.5")));

  // 1. An uninterrupted run.
  ASSERT_TRUE(Succeeded(RunCommand(JoinArgs(Args(root, "a", false)))));
  const std::vector<Json> log = LogRecords(root / "a/log.jsonl", "train");
  ASSERT_EQ(log.size(), static_cast<size_t>(kSteps));
  for (size_t i = 0; i < log.size(); ++i) EXPECT_EQ(log[i]["step"], static_cast<int64_t>(i + 1));
  for (const char* k : {"total", "face", "head"})
    EXPECT_LT(MeanOf(log, kSteps - 10, kSteps, "loss", k), 0.9 * MeanOf(log, 0, 10, "loss", k))
        << k;
  // In-batch top-1 is logged with its chance level (over 60 steps on these
  // tone clips it stays near chance: docs/latent.md).
  EXPECT_DOUBLE_EQ(log.back()["top1"]["chance"].get<double>(), 1.0 / 16);
  EXPECT_GT(log.back()["windows_per_s"].get<double>(), 0.0);

  // 2. The same run killed with -9 after a checkpoint, then resumed.
  ASSERT_TRUE(KillWhen(
      Args(root, "b", false),
      [&] {
        const auto list = io::ListCheckpoints(root / "b");
        return !list.empty() && list.back().first >= 20;
      },
      120));
  // Resuming against another encoder is refused, naming both files.
  const testing::CommandResult other = RunCommand(JoinArgs(Args(root, "b", true, "enc2")));
  EXPECT_FALSE(other.ok());
  EXPECT_NE(other.output.find("enc2/model.safetensors"), std::string::npos) << other.output;
  EXPECT_NE(other.output.find("config.json"), std::string::npos) << other.output;
  ASSERT_TRUE(Succeeded(RunCommand(JoinArgs(Args(root, "b", true)))));
  const std::string final_name = "checkpoints/" + io::CheckpointDirName(kSteps);
  for (const char* f : {"model.safetensors", "optimizer.safetensors", "state.json", "config.json"})
    EXPECT_EQ(io::ReadFile(root / ("a/" + final_name + "/" + f)),
              io::ReadFile(root / ("b/" + final_name + "/" + f)))
        << f << " differs after kill -9 and --resume";
  const std::vector<Json> resumed = LogRecords(root / "b/log.jsonl", "train");
  ASSERT_EQ(resumed.size(), log.size());
  for (size_t i = 0; i < log.size(); ++i)
    EXPECT_EQ(resumed[i]["loss"], log[i]["loss"]) << "step " << i + 1;

  // 3. The library reads the run; its encoder is the one trained against.
  const LatentSpace space = LatentSpace::Load(root / "a");
  EXPECT_EQ(space.encoder_fingerprint(), mase::EncoderFingerprint(root / "enc"));
  EXPECT_EQ(space.dim(), 32);
  space.RequireEncoder(root / "enc");
  EXPECT_THROW(space.RequireEncoder(root / "enc2"), Error);

  // 4. eval --latent: predictions equal to the ground truth score as it does.
  ASSERT_TRUE(Succeeded(RunCommand(kCli + " flame-synth --quiet --output " + (root / "flame"))));
  ASSERT_TRUE(Succeeded(RunCommand(kCli + " eval --quiet --flame " + (root / "flame/model.npz") +
                                   " --regions " + (root / "flame/regions.npz") + " --gt " +
                                   (root / "data") + " --pred " + (root / "data") + " --output " +
                                   (root / "report.json") + " --markdown " + (root / "report.md") +
                                   " --latent " + (root / "a"))));
  const Json report = LoadJsonFile(root / "report.json");
  ASSERT_TRUE(report.contains("latent_consistency")) << report.dump();
  const Json& lc = report["latent_consistency"];
  EXPECT_EQ(lc["clips"], 12);
  for (const char* m : {"face", "head"}) {
    EXPECT_DOUBLE_EQ(lc["pred"][m].get<double>(), lc["gt"][m].get<double>()) << m;
    EXPECT_GT(lc["gt"][m].get<double>(), -1.0);
    EXPECT_LT(lc["gt"][m].get<double>(), 1.0);
  }
  EXPECT_NE(io::ReadFile(root / "report.md").find("Speech–motion consistency"), std::string::npos);
  // eval with an encoder the space was not trained against.
  const testing::CommandResult bad_eval =
      RunCommand(kCli + " eval --quiet --flame " + (root / "flame/model.npz") + " --regions " +
                 (root / "flame/regions.npz") + " --gt " + (root / "data") + " --pred " +
                 (root / "data") + " --output " + (root / "r2.json") + " --latent " + (root / "a") +
                 " --encoder " + (root / "enc2"));
  EXPECT_FALSE(bad_eval.ok());
  EXPECT_NE(bad_eval.output.find("enc2/model.safetensors"), std::string::npos) << bad_eval.output;
  EXPECT_FALSE(fs::exists(root / "r2.json"));

  // 5. Bad input, each refused before the run folder exists.
  auto refused = [&](const std::vector<std::string>& args, const std::string& run,
                     const std::string& needle) {
    const testing::CommandResult r = RunCommand(JoinArgs(args));
    EXPECT_FALSE(r.ok()) << r.command;
    EXPECT_NE(r.output.find(needle), std::string::npos) << r.command << "\n" << r.output;
    EXPECT_FALSE(fs::exists(root / run)) << run << " was created";
  };
  std::vector<std::string> wide = Args(root, "c", false, "wide");
  wide.insert(wide.end(), {"--set", "model.speech_dim=32"});
  refused(wide, "c", "model.speech_dim");
  io::MakeDirs(root / "empty");
  std::vector<std::string> empty = Args(root, "d", false);
  empty[5] = root / "empty";
  refused(empty, "d", root / "empty");
  std::vector<std::string> no_enc = Args(root, "e", false, "missing");
  refused(no_enc, "e", root / "missing");
  // Resuming run a with an encoder of another width.
  const testing::CommandResult r = RunCommand(JoinArgs(Args(root, "a", true, "wide")));
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.output.find("speech_dim"), std::string::npos) << r.output;

  // 6. Data parallel: 2 and 3 Gloo processes encode their rows of a global
  // batch of 12 and InfoNCE runs over the gathered batch: what one process
  // computes; a distributed run resumes bit for bit.
  io::MakeDirs(root / "dp");
  testing::CheckDataParallel(
      root / "dp", [&](const std::string& run, bool resume, bool distributed) {
        std::vector<std::string> a = {kCli,
                                      "train-latent",
                                      "--encoder",
                                      root / "enc",
                                      "--data",
                                      root / "data",
                                      "--output",
                                      run,
                                      "--quiet",
                                      "--config",
                                      SourcePath("configs/latent_tiny.json")};
        for (const char* s : {"train.device=cpu", "train.batch=12", "train.steps=6",
                              "train.log_every=1", "train.checkpoint_every=3"})
          a.insert(a.end(), {"--set", s});
        if (resume) a.push_back("--resume");
        if (distributed) a.push_back("--distributed");
        return a;
      });
}

}  // namespace
}  // namespace ethead::latent
