// The data-parallel check every trainer's test runs (`ethead train`,
// `ethead pretrain`, `ethead train-latent` --distributed): N Gloo processes,
// each with its share of the global batch, against one process with the
// whole batch.
#ifndef ETHEAD_TESTS_COMMON_DATA_PARALLEL_H_
#define ETHEAD_TESTS_COMMON_DATA_PARALLEL_H_

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "common/test_util.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/file_util.h"
#include "ethead/io/safetensors.h"

namespace ethead::testing {

// A trainer's command line for run folder `run`: 6 steps, a log record every
// step, checkpoints at steps 3 and 6 (both kept); `resume`, `distributed`
// add their flags.
using RunArgs =
    std::function<std::vector<std::string>(const std::string& run, bool resume, bool distributed)>;

// ||a - b|| / ||a - a_before|| over the floating tensors of three
// model.safetensors: how far two runs ended apart, relative to how far one of
// them moved over its last three steps. Adam's steps are about lr wherever a
// gradient is not zero, so a wrong gradient moves a weight as far as a right
// one: the ratio is near 1 for a wrong data-parallel run and near 0 for a right one.
inline double RelativeGap(const std::string& a, const std::string& b, const std::string& before) {
  const io::TensorMap ta = io::LoadSafeTensors(a), tb = io::LoadSafeTensors(b),
                      t0 = io::LoadSafeTensors(before);
  double gap = 0.0, moved = 0.0;
  for (const auto& [name, x] : ta) {
    if (!at::isFloatingType(x.scalar_type())) continue;
    const at::Tensor xa = x.to(at::kDouble);
    gap += (xa - tb.at(name).to(at::kDouble)).pow(2).sum().item<double>();
    moved += (xa - t0.at(name).to(at::kDouble)).pow(2).sum().item<double>();
  }
  return std::sqrt(gap) / std::max(std::sqrt(moved), 1e-30);
}

// One process, then 2 and 3 processes (Gloo, one thread each) on the same
// global batch: every step's logged total loss agrees with one process's
// (1e-5 relative at step 1, where the weights are equal; 1e-4 later), and the
// final weights are within 1% of the last three steps' motion. Then a copy
// of the 2-process run without its last checkpoint, resumed over 2
// processes, ends with the same files bit for bit.
inline void CheckDataParallel(const std::string& root, const RunArgs& make) {
  namespace fs = std::filesystem;
  const std::string last = "checkpoints/" + io::CheckpointDirName(6);
  const std::string mid = "checkpoints/" + io::CheckpointDirName(3);
  ASSERT_TRUE(Succeeded(RunCommand(JoinArgs(make(root + "/single", false, false)))));
  const std::vector<Json> one = LogRecords(root + "/single/log.jsonl", "train");
  ASSERT_EQ(one.size(), 6u);
  for (int world : {2, 3}) {
    const std::string run = root + "/dist" + std::to_string(world);
    ASSERT_TRUE(Succeeded(RunRanks(make(run, false, true), world))) << world << " processes";
    const std::vector<Json> log = LogRecords(run + "/log.jsonl", "train");
    ASSERT_EQ(log.size(), one.size()) << world << " processes";
    double worst = 0.0;
    for (size_t i = 0; i < log.size(); ++i) {
      const double a = one[i]["loss"]["total"].get<double>();
      const double b = log[i]["loss"]["total"].get<double>();
      worst = std::max(worst, std::abs(a - b) / std::abs(a));
      EXPECT_LE(std::abs(a - b), (i == 0 ? 1e-5 : 1e-4) * std::abs(a))
          << world << " processes, step " << i + 1 << ": " << a << " vs " << b;
    }
    const double gap = RelativeGap(root + "/single/" + last + "/model.safetensors",
                                   run + "/" + last + "/model.safetensors",
                                   root + "/single/" + mid + "/model.safetensors");
    EXPECT_LT(gap, 0.01) << world << " processes: the weights ended " << gap
                         << " of the last steps' motion apart";
    std::printf(
        "data parallel, %d Gloo processes: loss within %.2e (relative), weights %.2e of "
        "the last three steps' motion apart\n",
        world, worst, gap);
  }
  // Resume bit for bit: dist2 as if killed after its step-3 checkpoint.
  const std::string copy = root + "/dist2-resumed";
  fs::copy(root + "/dist2", copy, fs::copy_options::recursive);
  fs::remove_all(copy + "/" + last);
  ASSERT_TRUE(Succeeded(RunRanks(make(copy, true, true), 2)));
  for (const char* f : {"model.safetensors", "optimizer.safetensors", "state.json"})
    EXPECT_EQ(io::ReadFile(root + "/dist2/" + last + "/" + f),
              io::ReadFile(copy + "/" + last + "/" + f))
        << f << " differs after a distributed --resume";
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_COMMON_DATA_PARALLEL_H_
