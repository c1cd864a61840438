// flame/motion_filters.h against scipy (tests/real/filters_reference.py):
// Savitzky-Golay with scipy's default edge mode, linear and slerp resampling
// at fractional positions (30 -> 25 fps, clamped ends), tangent-space
// smoothing of rotations, step angles and relative rotations.
#include "ethead/flame/motion_filters.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"

namespace ethead::flame {
namespace {

io::TensorMap Reference(const io::TensorMap& in) {
  testing::TempDir dir;
  io::WriteNpz(dir / "in.npz", in, false);
  const testing::CommandResult r =
      testing::RunPython("real/filters_reference.py", (dir / "in.npz") + " " + (dir / "out.npz"));
  ETHEAD_CHECK(r.ok(), "reference failed: ", r.command, "\n", r.output);
  return io::ReadNpz(dir / "out.npz");
}

void ExpectClose(const at::Tensor& got, const at::Tensor& want, double atol, const char* what) {
  ASSERT_EQ(got.sizes(), want.sizes()) << what;
  const double err = (got.to(at::kDouble) - want.to(at::kDouble)).abs().max().item<double>();
  EXPECT_LE(err, atol) << what;
}

TEST(MotionFilters, MatchScipy) {
  at::manual_seed(3);
  struct Case {
    int64_t t, window, order;
    at::Tensor aa, x, positions;
  };
  std::vector<Case> cases = {{60, 9, 2}, {31, 5, 3}, {12, 11, 2}};
  io::TensorMap in;
  for (size_t k = 0; k < cases.size(); ++k) {
    Case& c = cases[k];
    // A smooth head motion plus noise, within 1 rad of identity.
    const at::Tensor time = at::arange(c.t, at::kDouble).unsqueeze(1) / 30.0;
    c.aa = 0.4 * at::sin(time * at::tensor({1.3, 2.1, 0.7}, at::kDouble) + 0.5) +
           0.02 * at::randn({c.t, 3}, at::kDouble);
    c.x = at::randn({c.t, 4}, at::kDouble).cumsum(0);
    // 30 fps sources sampled at 25 fps, past both ends.
    c.positions = at::arange(-2, c.t + 3, at::kDouble) * 30.0 / 25.0;
    const std::string p = "c" + std::to_string(k) + "_";
    in[p + "x"] = c.x;
    in[p + "aa"] = c.aa;
    in[p + "positions"] = c.positions;
    in[p + "window"] = at::tensor(c.window);
    in[p + "order"] = at::tensor(c.order);
  }
  const io::TensorMap ref = Reference(in);
  for (size_t k = 0; k < cases.size(); ++k) {
    const Case& c = cases[k];
    const std::string p = "c" + std::to_string(k) + "_";
    SCOPED_TRACE(p);
    ExpectClose(SavitzkyGolay(c.x, c.window, c.order), ref.at(p + "savgol"), 1e-9, "savgol");
    ExpectClose(InterpolateRows(c.x, c.positions), ref.at(p + "interp"), 1e-12, "interp");
    ExpectClose(SlerpRows(c.aa, c.positions), ref.at(p + "slerp"), 1e-9, "slerp");
    ExpectClose(SmoothRotations(c.aa, c.window, c.order), ref.at(p + "smooth_rot"), 1e-9,
                "smooth_rot");
    ExpectClose(StepAngles(c.aa), ref.at(p + "step_angles"), 1e-7, "step_angles");
    ExpectClose(RelativeRotation(c.aa.narrow(0, 0, 1), c.aa), ref.at(p + "relative"), 1e-9,
                "relative");
  }
}

TEST(MotionFilters, ShortClipsAndBadArguments) {
  const at::Tensor x = at::randn({3, 2}, at::kDouble);
  // A window longer than the clip shrinks to the clip (3 > order 2: a
  // quadratic through three points reproduces them).
  ExpectClose(SavitzkyGolay(x, 9, 2), x, 1e-12, "short clip");
  EXPECT_THROW(SavitzkyGolay(x, 4, 2), Error);
  EXPECT_THROW(SavitzkyGolay(x, 5, 5), Error);
  EXPECT_THROW(SlerpRows(x, at::zeros({2}, at::kDouble)), Error);  // not (N, 3)
}

}  // namespace
}  // namespace ethead::flame
