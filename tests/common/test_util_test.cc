// The shared test helpers themselves: AllClose against the definition
// torch.allclose documents (|a - e| <= atol + rtol * |e|, e the second
// argument) and against LibTorch's own at::isclose, commands and their exit
// status, scratch folders, raw files.
#include "common/test_util.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>

namespace ethead::testing {
namespace {

namespace fs = std::filesystem;

at::Tensor T(std::vector<double> v) { return at::tensor(v, at::kDouble); }

TEST(AllClose, TheBoundIsAtolPlusRtolTimesExpected) {
  // Binary fractions, so the sums are exact: e = 64, bound = 0.25 + 64 / 64.
  EXPECT_TRUE(AllClose(T({65.25}), T({64.0}), 0.25, 1.0 / 64));
  EXPECT_TRUE(AllClose(T({62.75}), T({64.0}), 0.25, 1.0 / 64));
  EXPECT_FALSE(AllClose(T({65.25 + std::ldexp(1.0, -40)}), T({64.0}), 0.25, 1.0 / 64));
  EXPECT_FALSE(AllClose(T({65.25}), T({64.0}), 0.25, 0.0));      // without the relative term
  EXPECT_FALSE(AllClose(T({65.25}), T({64.0}), 0.0, 1.0 / 64));  // without the absolute one
  // The relative term scales with the expected value, not the actual one.
  EXPECT_FALSE(AllClose(T({1e-9}), T({0.0}), 0.0, 1.0));
  EXPECT_TRUE(AllClose(T({0.0}), T({1e-9}), 0.0, 1.0));
  EXPECT_TRUE(AllClose(T({-3.5}), T({-3.5}), 0.0, 0.0));
  EXPECT_TRUE(AllClose(at::zeros({0}), at::zeros({0}), 0.0, 0.0));
}

TEST(AllClose, NanAndInfinities) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::nan("");
  EXPECT_FALSE(AllClose(T({nan}), T({nan}), 1.0, 1.0));
  EXPECT_FALSE(AllClose(T({1.0, nan}), T({1.0, 1.0}), 1.0, 1.0));
  EXPECT_FALSE(AllClose(T({1.0}), T({nan}), 1.0, 1.0));
  EXPECT_TRUE(AllClose(T({inf, -inf}), T({inf, -inf}), 0.0, 0.0));
  EXPECT_FALSE(AllClose(T({inf}), T({-inf}), 1.0, 1.0));
  EXPECT_FALSE(AllClose(T({1e300}), T({inf}), 1.0, 1.0));  // rtol * inf does not make it close
  EXPECT_FALSE(AllClose(T({inf}), T({1e300}), 1.0, 1.0));
}

TEST(AllClose, AgreesWithAtIsClose) {
  // Element by element on values over twelve decades, against LibTorch's
  // at::isclose (other, rtol, atol), for several tolerance pairs.
  at::manual_seed(0);
  const at::Tensor e = at::randn({4000}, at::kDouble) * at::pow(10.0, at::randint(-6, 6, {4000}));
  const at::Tensor a =
      e + e.abs() * at::randn({4000}, at::kDouble) * 1e-5 + at::randn({4000}, at::kDouble) * 1e-7;
  for (auto [atol, rtol] : std::vector<std::pair<double, double>>{
           {1e-7, 1e-5}, {1e-6, 0.0}, {0.0, 1e-5}, {1e-8, 3e-5}}) {
    const at::Tensor want = at::isclose(a, e, rtol, atol);
    int64_t mismatches = 0;
    for (int64_t i = 0; i < e.numel(); ++i)
      mismatches += static_cast<bool>(AllClose(a.narrow(0, i, 1), e.narrow(0, i, 1), atol, rtol)) !=
                    want[i].item<bool>();
    EXPECT_EQ(mismatches, 0) << "atol " << atol << " rtol " << rtol;
    EXPECT_EQ(static_cast<bool>(AllClose(a, e, atol, rtol)), want.all().item<bool>());
    // Both outcomes occur for these tolerances, so the comparison means something.
    EXPECT_GT(want.sum().item<int64_t>(), 0);
    EXPECT_LT(want.sum().item<int64_t>(), e.numel());
  }
}

TEST(AllClose, ReportsTheErrorsAndTheWorstElement) {
  at::Tensor e = at::arange(6, at::kDouble).reshape({2, 3}) + 1;  // 1..6
  at::Tensor a = e.clone();
  a[0][1] += 0.5;  // error 0.5 of 2: rel 0.25
  a[1][2] += 1.2;  // error 1.2 of 6: rel 0.2, furthest outside 0.1 + 0.1 * |e|
  const ::testing::AssertionResult r = AllClose(a, e, 0.1, 0.1);
  EXPECT_FALSE(r);
  const std::string msg = r.message();
  EXPECT_NE(msg.find("2 of 6 elements outside"), std::string::npos) << msg;
  EXPECT_NE(msg.find("max abs error 1.2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("max rel error 0.25"), std::string::npos) << msg;
  EXPECT_NE(msg.find("worst at [1, 2]: actual 7.2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("expected 6"), std::string::npos) << msg;
  // A success says how close it was.
  const std::string ok = AllClose(a, e, 1.25, 0.0).message();
  EXPECT_NE(ok.find("all 6 of 6 elements within"), std::string::npos) << ok;
  // Shapes must agree, without broadcasting; any dtype is compared in float64.
  EXPECT_FALSE(AllClose(e, e.reshape({3, 2}), 1.0, 1.0));
  EXPECT_FALSE(AllClose(e.select(0, 0), e, 1.0, 1.0));
  EXPECT_NE(
      std::string(AllClose(e, e.t(), 1.0, 1.0).message()).find("[2, 3] against expected [3, 2]"),
      std::string::npos);
  EXPECT_TRUE(AllClose(e.to(at::kFloat), e, 0.0, 0.0));
  EXPECT_FALSE(AllClose(at::full({1}, 0.1f), T({0.1}), 1e-9, 0.0));  // float32 rounding of 0.1
}

TEST(AllClose, Vectors) {
  EXPECT_TRUE(AllClose(std::vector<float>{1.0f, 2.0f}, std::vector<double>{1.0, 2.0}, 0, 0));
  EXPECT_FALSE(AllClose(std::vector<double>{1.0, 2.5}, std::vector<double>{1.0, 2.0}, 0.1, 0.1));
  EXPECT_TRUE(AllClose(std::vector<double>{1.0, 2.15}, std::vector<double>{1.0, 2.0}, 0.1, 0.05));
  EXPECT_FALSE(AllClose(std::vector<float>{1.0f}, std::vector<float>{1.0f, 2.0f}, 1, 1));
  const std::string msg =
      AllClose(std::vector<double>{0, 0, 0, 9}, std::vector<double>{0, 0, 0, 0}, 0, 0).message();
  EXPECT_NE(msg.find("worst at [3]"), std::string::npos) << msg;
}

TEST(Commands, ExitStatusAndOutput) {
  CommandResult r = RunCommand("echo to-stdout; echo to-stderr >&2; exit 3");
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.output.find("to-stdout"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("to-stderr"), std::string::npos) << r.output;
  const ::testing::AssertionResult s = Succeeded(r);
  EXPECT_FALSE(s);
  EXPECT_NE(std::string(s.message()).find("exited with 3"), std::string::npos) << s.message();
  EXPECT_NE(std::string(s.message()).find("to-stderr"), std::string::npos) << s.message();
  EXPECT_EQ(RunCommand("kill -9 $$").exit_code, -1);  // killed by a signal
  r = RunCommand("printf 'a\\nb'");
  EXPECT_TRUE(Succeeded(r));
  EXPECT_EQ(r.output, "a\nb");
  EXPECT_TRUE(HaveProgram("sh"));
  EXPECT_FALSE(HaveProgram("no-such-program-ethead"));
}

TEST(Commands, PythonScriptsUnderTests) {
  TempDir dir;
  // tests/train/make_clips.py <out> <clips>: one clip, an .npz beside a .wav.
  ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir / "clips 1")));
  int wavs = 0, npzs = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir / "clips")) {
    wavs += e.path().extension() == ".wav";
    npzs += e.path().extension() == ".npz";
  }
  EXPECT_EQ(wavs, 1);
  EXPECT_EQ(npzs, 1);
  const CommandResult missing = RunPython("no/such_script.py");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.command.find(SourcePath("tests/no/such_script.py")), std::string::npos);
  EXPECT_TRUE(fs::exists(SourcePath("tests/common/test_util.h")));
}

TEST(TempDir, FreshAndRemoved) {
  std::string kept;
  {
    TempDir a, b;
    EXPECT_NE(a.path(), b.path());
    EXPECT_TRUE(fs::is_directory(a.path()));
    EXPECT_TRUE(fs::is_empty(a.path()));
    EXPECT_EQ(a / "x", a.path() + "/x");
    EXPECT_EQ(a.Path("x"), a / "x");
    fs::create_directories(a / "sub/deeper");
    std::ofstream(a / "sub/deeper/f.txt") << "data";
    kept = a.path();
  }
  EXPECT_FALSE(fs::exists(kept));
}

TEST(RawFiles, RoundTripAndNumpyReadsThem) {
  TempDir dir;
  const std::vector<float> v = {1.5f, -2.25f, 3.0f};
  WriteRaw(dir / "v.f32", v);
  EXPECT_EQ(ReadRaw<float>(dir / "v.f32"), v);
  EXPECT_EQ(fs::file_size(dir / "v.f32"), 12u);
  const CommandResult r = RunCommand(std::string(ETHEAD_PYTHON) +
                                     " -c \"import numpy, sys; print(numpy.fromfile(sys.argv[1], "
                                     "numpy.float32).tolist())\" " +
                                     (dir / "v.f32"));
  ASSERT_TRUE(Succeeded(r));
  EXPECT_EQ(r.output, "[1.5, -2.25, 3.0]\n");
}

}  // namespace
}  // namespace ethead::testing

namespace ethead::testing {
namespace {

TEST(TestUtil, LogRecordsMeanOfSpawnQuiet) {
  TempDir d;
  std::ofstream(d / "log.jsonl") << R"({"type":"train","step":1,"loss":{"total":1.0}})"
                                 << "\n"
                                 << R"({"type":"val","step":1})"
                                 << "\n"
                                 << R"({"type":"train","step":2,"loss":{"total":3.0}})"
                                 << "\n";
  const std::vector<Json> r = LogRecords(d / "log.jsonl", "train");
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[1]["step"], 2);
  EXPECT_DOUBLE_EQ(MeanOf(r, 0, 2, "loss", "total"), 2.0);
  EXPECT_DOUBLE_EQ(MeanOf(r, 0, 2, "step"), 1.5);
  EXPECT_EQ(JoinArgs({"a", "b c", "d"}), "a b c d");
  EXPECT_EQ(LastJsonLine("log\n{\"a\": 1}\nmore\n{\"b\": 2}\ntail\n")["b"], 2);
  EXPECT_THROW(LastJsonLine("no json here\n"), Json::exception);
  const pid_t pid = SpawnQuiet({"/bin/sh", "-c", "echo noise; exit 3"});
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 3);
  // KillWhen: killed once the condition holds; a process that ends first fails.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(KillWhen(
      {"/bin/sleep", "30"},
      [&] { return std::chrono::steady_clock::now() - t0 > std::chrono::milliseconds(100); }, 10));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(5));
  EXPECT_FALSE(KillWhen(
      {"/bin/true"}, [] { return false; }, 10));
  EXPECT_FALSE(KillWhen(
      {"/bin/sleep", "30"}, [] { return false; }, 0.2));
}

}  // namespace
}  // namespace ethead::testing
