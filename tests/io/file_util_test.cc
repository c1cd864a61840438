// The output policy of io/file_util.h (docs/reliability.md): what a command
// may replace, what it refuses, and the input-side checks (special files,
// symlink loops). Each test is the mechanism behind a defect of issue #24.
#include "ethead/io/file_util.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/output_policy.h"

namespace ethead::io {
namespace {

namespace fs = std::filesystem;
using ethead::testing::TempDir;

void Touch(const std::string& path, const std::string& text = "keep\n") {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path) << text;
}

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

bool Has(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// `export --output <folder with the user's files>` deleted them (defect 1).
TEST(OutputPolicy, AtomicDirectoryNeverReplacesSomeoneElsesFolder) {
  TempDir d;
  Touch(d / "v/notes.txt");
  const std::string e = ErrorOf([&] { AtomicDirectory dir(d / "v"); });
  EXPECT_TRUE(Has(e, "not written by ethead")) << e;
  EXPECT_TRUE(Has(e, d / "v")) << e;
  EXPECT_TRUE(fs::exists(d / "v/notes.txt"));
  // Nothing was left beside it either.
  EXPECT_EQ(std::distance(fs::directory_iterator(d.path()), fs::directory_iterator()), 1);
}

TEST(OutputPolicy, AtomicDirectoryReplacesItsOwnAndEmptyFolders) {
  TempDir d;
  {
    AtomicDirectory dir(d / "v");
    Touch(dir.Path("a.obj"));
    dir.Commit();
  }
  EXPECT_TRUE(fs::exists(d / ("v/" + std::string(kOutputMarker))));
  {
    AtomicDirectory dir(d / "v");  // its own: replaced
    Touch(dir.Path("b.obj"));
    dir.Commit();
  }
  EXPECT_FALSE(fs::exists(d / "v/a.obj"));
  EXPECT_TRUE(fs::exists(d / "v/b.obj"));
  fs::create_directory(d / "empty");
  AtomicDirectory dir(d / "empty");
  dir.Commit();
  EXPECT_TRUE(fs::exists(fs::path(d / "empty") / kOutputMarker));
}

TEST(OutputPolicy, AFileIsNotAFolder) {
  TempDir d;
  Touch(d / "f.txt");
  const std::string e = ErrorOf([&] { AtomicDirectory dir(d / "f.txt"); });
  EXPECT_TRUE(Has(e, "exists and is a file")) << e;
  EXPECT_TRUE(fs::is_regular_file(d / "f.txt"));
  EXPECT_TRUE(Has(ErrorOf([&] { CheckOutputFile(d.path()); }), "exists and is a folder"));
}

TEST(OutputPolicy, WriterMarkerAlsoCounts) {
  TempDir d;
  Touch(d / "run/state.json", "{}");
  Touch(d / "run/model.safetensors");
  EXPECT_EQ(ErrorOf([&] { CheckOutputFolder(d / "run", "state.json"); }), "");
  EXPECT_TRUE(Has(ErrorOf([&] { CheckOutputFolder(d / "run"); }), "not written by ethead"));
}

TEST(OutputPolicy, ClaimMarksTheFolderOnce) {
  TempDir d;
  ClaimOutputFolder(d / "out", "test");
  Touch(d / "out/a.npz");
  EXPECT_EQ(ErrorOf([&] { ClaimOutputFolder(d / "out", "test"); }), "");  // reused
  Touch(d / "user/x.txt");
  EXPECT_TRUE(Has(ErrorOf([&] { ClaimOutputFolder(d / "user", "test"); }), "not written"));
  EXPECT_FALSE(fs::exists(fs::path(d / "user") / kOutputMarker));
}

// `infer --output <the input folder>` overwrote the ground truth (defect 1).
TEST(OutputPolicy, OutputsNeverAliasInputs) {
  TempDir d;
  Touch(d / "in/a.wav");
  Touch(d / "in/a.npz");
  EXPECT_TRUE(Has(ErrorOf([&] { CheckNoAlias(d / "in", {d / "in"}); }), "is the input"));
  EXPECT_TRUE(Has(ErrorOf([&] { CheckNoAlias(d / "in/./", {d / "in"}); }), "is the input"));
  EXPECT_TRUE(Has(ErrorOf([&] { CheckNoAlias(d.path(), {d / "in/a.npz"}); }), "holds the input"));
  EXPECT_TRUE(Has(ErrorOf([&] { CheckNoAlias(d / "in/pred", {d / "in"}); }),
                  "lies inside the input folder"));
  fs::create_symlink(d / "in", d / "link");
  EXPECT_TRUE(Has(ErrorOf([&] { CheckNoAlias(d / "link", {d / "in"}); }), "is the input"));
  fs::create_hard_link(d / "in/a.npz", d / "hard.npz");
  EXPECT_TRUE(
      Has(ErrorOf([&] { CheckNoAlias(d / "hard.npz", {d / "in/a.npz"}); }), "is the input"));
  EXPECT_EQ(ErrorOf([&] { CheckNoAlias(d / "out", {d / "in"}); }), "");
}

// A FIFO as --input blocked forever (defect 7).
TEST(InputPolicy, SpecialFilesAreRefused) {
  TempDir d;
  ASSERT_EQ(::mkfifo((d / "p.wav").c_str(), 0600), 0);
  const std::string e = ErrorOf([&] { ReadFile(d / "p.wav"); });
  EXPECT_TRUE(Has(e, "FIFO")) << e;
  EXPECT_TRUE(Has(e, d / "p.wav")) << e;
  EXPECT_TRUE(Has(ErrorOf([&] { CheckInputFile("/dev/null"); }), "character device"));
  EXPECT_TRUE(Has(ErrorOf([&] { ListFiles(d.path(), {".wav"}); }), "FIFO"));
}

// A symlink loop was followed 40 levels deep (defect 7).
TEST(InputPolicy, SymlinkLoopsAreWalkedOnce) {
  TempDir d;
  Touch(d / "in/a.wav");
  Touch(d / "in/sub/b.wav");
  Touch(d / "in/sub/c.txt");
  fs::create_directory_symlink("..", d / "in/sub/up");
  fs::create_directory_symlink(d / "in", d / "in/self");
  const auto files = ListFiles(d / "in", {".wav"});
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0], d / "in/a.wav");
  EXPECT_EQ(files[1], d / "in/sub/b.wav");
}

}  // namespace
}  // namespace ethead::io
