// Errors, device strings, seeding, progress formatting and argument parsing.
#include <ATen/Functions.h>
#include <ATen/Parallel.h>
#include <dlfcn.h>
#include <gtest/gtest.h>

#include "ethead/core/args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"

namespace ethead {
namespace {

TEST(Error, ContextChainsOutermostFirst) {
  try {
    WithContext("reading 'a.npz'",
                [] { WithContext("member 'exp'", [] { ETHEAD_FAIL("bad shape ", 3); }); });
    FAIL();
  } catch (const Error& e) {
    EXPECT_STREQ(e.what(), "reading 'a.npz': member 'exp': bad shape 3");
    EXPECT_EQ(e.message(), "bad shape 3");
  }
}

TEST(Device, ParsesAndRejects) {
  EXPECT_EQ(ParseDevice("cpu"), c10::Device(c10::kCPU));
  EXPECT_EQ(ParseDevice("auto").is_cuda(), CudaAvailable());
  for (const char* bad : {"gpu", "cuda:", "cuda:x", "cuda0", "CPU", ""}) {
    try {
      ParseDevice(bad);
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("expected auto, cpu, cuda or cuda:N"), std::string::npos)
          << e.what();
    }
  }
  if (!CudaAvailable()) {
    EXPECT_THROW(ParseDevice("cuda"), Error);
    EXPECT_THROW(ParseDevice("cuda:0"), Error);
  } else {
    EXPECT_EQ(ParseDevice("cuda:0"), c10::Device(c10::kCUDA, 0));
    EXPECT_THROW(ParseDevice("cuda:" + std::to_string(CudaDeviceCount())), Error);
  }
}

TEST(Device, CudaTensorRoundTrip) {
  if (!CudaAvailable()) GTEST_SKIP() << "no CUDA device";
  at::Tensor a = at::randn({64, 64});
  at::Tensor b = a.to(ParseDevice("cuda")).matmul(a.to(ParseDevice("cuda"))).cpu();
  EXPECT_TRUE(at::allclose(b, a.matmul(a), 1e-3, 1e-3));
}

TEST(Device, ThreadsGoToOnePoolWhenOpenBlasHasItsOwn) {
  // Read back through OpenBLAS's and LibTorch's own getters.
  using GetFn = int (*)();
  const auto parallel = reinterpret_cast<GetFn>(dlsym(RTLD_DEFAULT, "openblas_get_parallel"));
  const auto blas_threads =
      reinterpret_cast<GetFn>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  const int before = CpuThreads();  // restored at the end, in whichever pool holds it
  EXPECT_EQ(ConfigureThreads(2), 2);
  EXPECT_EQ(CpuThreads(), 2);
  if (parallel && parallel() == 1) {
    ASSERT_NE(blas_threads, nullptr);
    EXPECT_EQ(blas_threads(), 2);
    EXPECT_EQ(at::get_num_threads(), 1);
  } else {
    EXPECT_EQ(at::get_num_threads(), 2);
  }
  ConfigureThreads(before);
}

TEST(Random, SeedingRepeats) {
  SeedEverything(7);
  at::Tensor a = at::randn({16});
  SeedEverything(7);
  EXPECT_TRUE(at::equal(a, at::randn({16})));
  auto e1 = MakeEngine(7, 0), e2 = MakeEngine(7, 0), e3 = MakeEngine(7, 1);
  EXPECT_EQ(e1(), e2());
  EXPECT_NE(MakeEngine(7, 0)(), e3());
}

TEST(Progress, FormatsRateAndEta) {
  EXPECT_EQ(Progress::FormatDuration(0), "0:00");
  EXPECT_EQ(Progress::FormatDuration(125.4), "2:05");
  EXPECT_EQ(Progress::FormatDuration(3723), "1:02:03");
  EXPECT_EQ(Progress::FormatDuration(-1), "?");
  EXPECT_EQ(Progress::FormatLine("train", 50, 200, 10.0, "step", "loss 0.5"),
            "train 50/200 (25.0%) 5.00 step/s elapsed 0:10 ETA 0:30 loss 0.5");
  EXPECT_EQ(Progress::FormatLine("files", 300, 0, 2.0, "file", ""),
            "files 300 150 file/s elapsed 0:02");
  Progress::SetQuiet(true);
  EXPECT_FALSE(Progress::Enabled());
  Progress p("x", 10);
  for (int i = 0; i < 10; ++i) p.Advance();
  EXPECT_EQ(p.count(), 10);
  Progress::SetQuiet(false);
}

TEST(Args, ParsesAndReportsErrors) {
  std::string input, out;
  int64_t steps = 10;
  double lr = 0;
  bool flag = false;
  std::vector<std::string> sets;
  ArgParser p("ethead x", "x --input F", "test");
  p.AddString("input", &input, "input", /*required=*/true);
  p.AddInt("steps", &steps, "steps");
  p.AddDouble("lr", &lr, "lr");
  p.AddFlag("flag", &flag, "flag");
  p.AddRepeated("set", &sets, "override");
  std::vector<std::string> argv_s = {"--input", "a.wav",  "--steps=20",  "--lr",
                                     "1e-4",    "--flag", "--set",       "a=1",
                                     "--set",   "b=2",    "--log-level", "warn"};
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  ASSERT_TRUE(p.Parse(static_cast<int>(argv.size()), argv.data()));
  EXPECT_EQ(input, "a.wav");
  EXPECT_EQ(steps, 20);
  EXPECT_DOUBLE_EQ(lr, 1e-4);
  EXPECT_TRUE(flag);
  EXPECT_EQ(sets, (std::vector<std::string>{"a=1", "b=2"}));
  EXPECT_EQ(spdlog::get_level(), spdlog::level::warn);

  auto error_of = [](std::vector<std::string> a) {
    std::string input;
    int64_t n = 0;
    ArgParser q("ethead x", "x", "t");
    q.AddString("input", &input, "i", true);
    q.AddInt("n", &n, "n");
    std::vector<char*> v;
    for (auto& s : a) v.push_back(s.data());
    try {
      q.Parse(static_cast<int>(v.size()), v.data());
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(error_of({"--input", "a", "--bogus"}).find("unknown option --bogus"),
            std::string::npos);
  EXPECT_NE(error_of({"--input"}).find("needs a value"), std::string::npos);
  EXPECT_NE(error_of({}).find("missing required option --input"), std::string::npos);
  EXPECT_NE(error_of({"--input", "a", "--n", "3x"}).find("expected an integer, got '3x'"),
            std::string::npos);
  EXPECT_NE(error_of({"--input", "a", "stray"}).find("unexpected argument 'stray'"),
            std::string::npos);
  EXPECT_NE(error_of({"--input", "a", "--log-level", "loud"}).find("unknown log level 'loud'"),
            std::string::npos);
}

}  // namespace
}  // namespace ethead
