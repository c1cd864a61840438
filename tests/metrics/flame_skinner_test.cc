// FlameSkinner on the synthetic FLAME model: zero-pose vertices agree with
// flame::SequenceVertices, the template is the zero-expression mesh, and the
// head joints move as rigid rotations about the neck joint.
#include "ethead/metrics/flame_skinner.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "ethead/flame/flame_model.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"

namespace ethead::metrics {
namespace {

TEST(FlameSkinner, VerticesTemplateAndHeadJoints) {
  const flame::FlameModel model =
      flame::FlameModel::FromArrays(flame::MakeSyntheticFlame(3).model, "synthetic")
          .To(at::kCPU, at::kDouble);
  at::manual_seed(1);
  const int64_t t = 7;
  flame::FlameSequence seq;
  seq.exp = at::randn({t, 50}, at::kDouble) * 0.5;
  seq.jaw = at::rand({t, 3}, at::kDouble) * at::tensor({0.2, 0.02, 0.02}, at::kDouble);
  seq.neck = at::randn({t, 3}, at::kDouble) * 0.2;
  seq.shape = at::randn({100}, at::kDouble) * 0.5;
  const FlameSkinner skin(model, /*chunk_frames=*/3);  // chunks of 3, 3, 1 frames

  const at::Tensor v = skin.FaceVertices(seq.exp, seq.jaw, seq.shape);
  ASSERT_EQ(v.sizes(), (at::IntArrayRef{t, 5023, 3}));
  const at::Tensor want = flame::SequenceVertices(model, seq, /*zero_pose=*/true);
  EXPECT_TRUE(at::allclose(v, want.to(at::kDouble), 1e-5, 1e-7));

  const at::Tensor tmpl = skin.Template(seq.shape);
  const at::Tensor zero_face =
      skin.FaceVertices(at::zeros({1, 50}, at::kDouble), at::zeros({1, 3}, at::kDouble), seq.shape);
  EXPECT_TRUE(at::allclose(tmpl, zero_face[0], 1e-12, 1e-12));

  // Joints without head rotation, then with it: jaw and eyes rotate rigidly
  // about the neck joint (the root stays at identity).
  const at::Tensor j = skin.HeadJoints(seq.exp, seq.jaw, seq.neck, seq.shape);
  ASSERT_EQ(j.sizes(), (at::IntArrayRef{t, 3, 3}));
  flame::FlameParams p;
  p.shape = seq.shape.view({1, -1});
  p.expression = seq.exp.unsqueeze(0);
  p.jaw_pose = seq.jaw.unsqueeze(0);
  const at::Tensor rest = model.Forward(p).joints[0];  // (T, 5, 3), zero neck
  const at::Tensor neck_joint = rest.select(1, 1).unsqueeze(1);
  const at::Tensor r = flame::AxisAngleToMatrix(seq.neck);  // (T, 3, 3)
  const at::Tensor expected =
      at::matmul(r, (rest.slice(1, 2, 5) - neck_joint).transpose(1, 2)).transpose(1, 2) +
      neck_joint;
  EXPECT_TRUE(at::allclose(j, expected, 1e-9, 1e-12));
  // The head rotation really moves them.
  EXPECT_GT((j - rest.slice(1, 2, 5)).abs().max().item<double>(), 1e-3);
}

}  // namespace
}  // namespace ethead::metrics
