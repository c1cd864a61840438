// Checkpoint folders: round trip, atomic replacement, and that a writer that
// dies half-way never leaves a half-written checkpoint behind.
#include "ethead/io/checkpoint.h"

#include <ATen/Functions.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"

namespace ethead::io {
namespace {

namespace fs = std::filesystem;
using ethead::testing::TempDir;

Checkpoint Make(int step) {
  Checkpoint c;
  c.model["layer.weight"] = at::full({4, 3}, static_cast<float>(step));
  c.optimizer["layer.weight.exp_avg"] = at::zeros({4, 3});
  c.config = {{"model", {{"width", 8}}}};
  c.state = {{"step", step}};
  return c;
}

TEST(Checkpoint, RoundTripAndReplace) {
  TempDir dir;
  const std::string ck = dir / "run/ckpt";
  SaveCheckpoint(ck, Make(1));
  SaveCheckpoint(ck, Make(2));  // replaces atomically
  Checkpoint c = LoadCheckpoint(ck);
  EXPECT_EQ(c.state["step"], 2);
  EXPECT_EQ(c.config["model"]["width"], 8);
  EXPECT_TRUE(at::equal(c.model.at("layer.weight"), at::full({4, 3}, 2.f)));
  EXPECT_EQ(c.optimizer.size(), 1u);
  size_t entries = 0;
  for (auto& e : fs::directory_iterator(dir / "run")) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1u) << "temporary folders left behind";
}

TEST(Checkpoint, FailedWriteKeepsThePreviousOne) {
  TempDir dir;
  const std::string ck = dir / "ckpt";
  SaveCheckpoint(ck, Make(1));
  Checkpoint bad = Make(2);
  bad.model["bad"] = at::ones({2}, at::kComplexFloat);  // not storable: throws mid-write
  EXPECT_THROW(SaveCheckpoint(ck, bad), Error);
  EXPECT_EQ(LoadCheckpoint(ck).state["step"], 1);
  size_t entries = 0;
  for (auto& e : fs::directory_iterator(dir.path())) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1u);
}

TEST(Checkpoint, KilledWriterLeavesNoFinalFolder) {
  TempDir dir;
  const std::string ck = dir / "ckpt";
  pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    AtomicDirectory out(ck);
    WriteFileAtomic(out.Path("model.safetensors"), "partial");
    ::kill(getpid(), SIGKILL);  // dies before Commit()
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  EXPECT_FALSE(fs::exists(ck));
  try {
    LoadCheckpoint(ck);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no such checkpoint folder"), std::string::npos);
  }
}

TEST(Checkpoint, MissingFileNamesIt) {
  TempDir dir;
  SaveCheckpoint(dir / "ck", Make(1));
  fs::remove(dir / "ck/state.json");
  try {
    LoadCheckpoint(dir / "ck");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("state.json"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ethead::io
