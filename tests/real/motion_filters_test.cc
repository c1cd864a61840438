// flame/motion_filters.h against scipy (tests/real/filters_reference.py):
// Savitzky-Golay with scipy's default edge mode, linear and slerp resampling
// at fractional positions (30 -> 25 fps, clamped ends), tangent-space
// smoothing of rotations, step angles and relative rotations.
#include "ethead/flame/motion_filters.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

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
  for (auto [t, window, order] :
       {std::tuple<int64_t, int64_t, int64_t>{60, 9, 2}, {31, 5, 3}, {12, 11, 2}}) {
    // A smooth head motion plus noise, within 1 rad of identity.
    const at::Tensor time = at::arange(t, at::kDouble).unsqueeze(1) / 30.0;
    const at::Tensor aa = 0.4 * at::sin(time * at::tensor({1.3, 2.1, 0.7}, at::kDouble) + 0.5) +
                          0.02 * at::randn({t, 3}, at::kDouble);
    const at::Tensor x = at::randn({t, 4}, at::kDouble).cumsum(0);
    // 30 fps sources sampled at 25 fps, past both ends.
    const at::Tensor positions = (at::arange(-2, t + 3, at::kDouble) * 30.0 / 25.0);
    const io::TensorMap ref = Reference({{"x", x},
                                         {"aa", aa},
                                         {"positions", positions},
                                         {"window", at::tensor(window)},
                                         {"order", at::tensor(order)}});
    ExpectClose(SavitzkyGolay(x, window, order), ref.at("savgol"), 1e-9, "savgol");
    ExpectClose(InterpolateRows(x, positions), ref.at("interp"), 1e-12, "interp");
    ExpectClose(SlerpRows(aa, positions), ref.at("slerp"), 1e-9, "slerp");
    ExpectClose(SmoothRotations(aa, window, order), ref.at("smooth_rot"), 1e-9, "smooth_rot");
    ExpectClose(StepAngles(aa), ref.at("step_angles"), 1e-7, "step_angles");
    ExpectClose(RelativeRotation(aa.narrow(0, 0, 1), aa), ref.at("relative"), 1e-9, "relative");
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
