// The run folder shared by the trainers: one writer at a time (also within
// one process: flock locks belong to the open file), a lock left by a dead
// process does not block, checkpoint rotation and the log cut on resume.
#include "ethead/train/run_folder.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::train {
namespace {

using ethead::testing::TempDir;
namespace fs = std::filesystem;

io::Checkpoint Small(float v) {
  io::Checkpoint ck;
  ck.model["w"] = at::full({2}, v);
  ck.state = {{"step", static_cast<int64_t>(v)}};
  return ck;
}

TEST(StepWindowTest, MeansInFloat64ExcludedTimeAndFixedNames) {
  StepWindow w;
  // float32 terms whose float32 running sum would round: 1e8 + 1 + 1 + 1.
  const std::vector<float> big = {1e8f, 1.f, 1.f, 1.f}, small = {0.25f, 0.5f, 0.75f, 1.f};
  for (size_t i = 0; i < big.size(); ++i)
    w.Add({{"big", at::scalar_tensor(big[i])}, {"small", at::scalar_tensor(small[i])}});
  EXPECT_EQ(w.steps(), 4);
  const auto m = w.Means();
  ASSERT_EQ(m.size(), 2u);
  EXPECT_EQ(m[0].first, "big");
  EXPECT_DOUBLE_EQ(m[0].second, (1e8 + 3.0) / 4.0);
  EXPECT_DOUBLE_EQ(m[1].second, 2.5 / 4.0);
  // A second's sleep inside Exclude is not training time.
  w.Exclude([] { usleep(1000 * 1000); });
  EXPECT_GT(w.StepsPerSecond(), 8.0);
  EXPECT_THROW(w.Add({{"big", at::scalar_tensor(1.f)}}), Error);
  EXPECT_THROW(w.Add({{"small", at::scalar_tensor(1.f)}, {"big", at::scalar_tensor(1.f)}}), Error);
  w.Reset();
  EXPECT_EQ(w.steps(), 0);
  EXPECT_TRUE(w.Means().empty());
  w.Add({{"other", at::scalar_tensor(2.f)}});  // a new window may log other names
  EXPECT_DOUBLE_EQ(w.Means()[0].second, 2.0);
  EXPECT_TRUE(Due(10, 5, 12) && Due(12, 5, 12) && !Due(11, 5, 12));
}

TEST(RunFolderTest, SecondWriterIsRefusedWithTheOwnersPid) {
  TempDir tmp;
  const std::string run = tmp.Path("run");
  auto first = std::make_unique<RunFolder>(run, /*resume=*/false, /*writer=*/true);
  try {
    RunFolder second(run, false, true);
    FAIL() << "a second writer was let in";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'" + run + "' is being written by another process (pid " +
                       std::to_string(getpid())),
              std::string::npos)
        << msg;
  }
  // A reader (another rank of a distributed run) takes no lock.
  EXPECT_NO_THROW(RunFolder(run, false, /*writer=*/false));
  first.reset();
  EXPECT_NO_THROW(RunFolder(run, false, true));
}

// A fresh run writes config.json and replaces log.jsonl: in a folder the
// user owns it would replace their files (issue: `train --output` into a
// foreign folder). Absent and empty folders are claimed; a run folder reused.
TEST(RunFolderTest, ForeignFolderIsRefusedAndNothingInItChanges) {
  TempDir tmp;
  const std::string mine = tmp.Path("notes");
  fs::create_directories(mine);
  io::WriteFileAtomic(mine + "/log.jsonl", "keep\n");
  try {
    RunFolder f(mine, /*resume=*/false, /*writer=*/true);
    FAIL() << "a fresh run took a folder ethead did not write";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'" + mine + "' exists, is not empty and was not written by ethead"),
              std::string::npos)
        << msg;
  }
  EXPECT_EQ(io::ReadFile(mine + "/log.jsonl"), "keep\n");
  EXPECT_FALSE(fs::exists(mine + "/run.lock"));
  EXPECT_FALSE(fs::exists(mine + "/" + io::kOutputMarker));

  const std::string empty = tmp.Path("empty");
  fs::create_directories(empty);
  { RunFolder f(empty, false, true); }
  EXPECT_TRUE(fs::exists(empty + "/" + io::kOutputMarker));
  { RunFolder again(empty, false, true); }  // its own folder (marker and lock)
}

TEST(RunFolderTest, LockOfAKilledProcessDoesNotBlock) {
  TempDir tmp;
  const std::string run = tmp.Path("run");
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    try {
      RunFolder f(run, false, true);
      const char c = 1;
      if (write(ready[1], &c, 1) != 1) _exit(2);
      pause();  // until SIGKILL
    } catch (...) {
    }
    _exit(1);
  }
  char c = 0;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  EXPECT_THROW(RunFolder(run, false, true), Error);  // the child holds it
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  close(ready[0]);
  close(ready[1]);
  // The lock file stays, naming the dead owner; it does not block.
  const Json owner = Json::parse(io::ReadFile(run + "/run.lock"));
  EXPECT_EQ(owner["pid"].get<int64_t>(), child);
  RunFolder f(run, false, true);
  EXPECT_EQ(Json::parse(io::ReadFile(run + "/run.lock"))["pid"].get<int64_t>(), getpid());
}

TEST(RunFolderTest, RotatesCheckpointsAndCutsTheLogOnResume) {
  TempDir tmp;
  const std::string run = tmp.Path("run");
  {
    RunFolder f(run, false, true);
    EXPECT_EQ(f.resume_from(), "");
    f.Start(Json{{"a", 1}});
    for (int s = 1; s <= 4; ++s) {
      f.Log({{"type", "train"}, {"step", s}});
      f.SaveCheckpoint(s, Small(static_cast<float>(s)), c10::Device(c10::kCPU), /*keep=*/2);
    }
    f.Log({{"type", "train"}, {"step", 5}});
  }
  std::ofstream(run + "/log.jsonl", std::ios::app) << "{\"type\": \"tr";  // cut by a kill
  fs::create_directories(run + "/checkpoints/step_00000005.tmp-abc");
  const auto list = io::ListCheckpoints(run);
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0].first, 3);
  EXPECT_THROW(RunFolder(run, /*resume=*/false, true), Error);  // holds checkpoints
  RunFolder f(run, /*resume=*/true, true);
  EXPECT_EQ(f.resume_from(), list[1].second);
  EXPECT_FALSE(fs::exists(run + "/checkpoints/step_00000005.tmp-abc"));
  f.TruncateLog(4);
  std::ifstream in(run + "/log.jsonl");
  std::string line;
  int64_t n = 0;
  while (std::getline(in, line)) EXPECT_EQ(Json::parse(line)["step"].get<int64_t>(), ++n);
  EXPECT_EQ(n, 4);
  EXPECT_EQ(Json::parse(io::ReadFile(run + "/config.json")), (Json{{"a", 1}}));
}

TEST(RunFolderTest, RngStateRoundTrips) {
  const c10::Device cpu(c10::kCPU);
  at::manual_seed(7);
  const Json state = RunFolder::RngState(cpu);
  const at::Tensor a = at::rand({5});
  at::rand({3});
  RunFolder::RestoreRng(state, cpu, "test");
  EXPECT_TRUE(at::equal(a, at::rand({5})));
  EXPECT_THROW(RunFolder::RestoreRng(Json{{"cpu_rng", "xyz"}}, cpu, "test"), Error);
}

}  // namespace
}  // namespace ethead::train
