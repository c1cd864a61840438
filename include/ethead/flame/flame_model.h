// The FLAME head model (Li et al. 2017) and its linear blend skinning, in
// LibTorch: batched over (batch, time), on any device, differentiable in every
// input. The formulation is the one of the `smplx` package's FLAME class:
//   v_shaped = v_template + shapedirs[..., :S] . shape + shapedirs[..., 300:300+E] . expression
//   joints   = J_regressor . v_shaped            (expression included, as smplx does)
//   pose     = (global, neck, jaw, left eye, right eye), axis-angle per joint
//   v_posed  = v_shaped + posedirs . vec(R_1..R_4 - I)   (the four non-root joints)
//   vertices = sum_j weights[:, j] * G_j(v_posed)        (kinematic chain of kintree_table)
// The model comes from an .npz with the official array names (see
// scripts/convert_flame.py for turning the licensed generic_model.pkl into one).
#ifndef ETHEAD_FLAME_FLAME_MODEL_H_
#define ETHEAD_FLAME_FLAME_MODEL_H_

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>
#include <c10/core/ScalarType.h>

#include <string>

#include "ethead/io/npy.h"

namespace ethead::flame {

inline constexpr int64_t kNumVertices = 5023;
inline constexpr int64_t kNumJoints = 5;         // global, neck, jaw, left eye, right eye
inline constexpr int64_t kShapeSpace = 300;      // shape components in shapedirs
inline constexpr int64_t kNumShape = 100;        // shape coefficients used by ethead
inline constexpr int64_t kNumExpression = 50;    // expression coefficients used by ethead
inline constexpr int64_t kNumPoseFeatures = 36;  // 4 non-root joints x 9

// Pose and blend-shape coefficients of a batch of sequences. Undefined
// tensors are zero. B and T come from the first defined of expression and the
// poses; `shape` is per sequence and broadcast over time.
struct FlameParams {
  at::Tensor shape;           // (B, S) or (B, T, S), S <= 300: the first S shape components
  at::Tensor expression;      // (B, T, E), E <= number of expression components (100)
  at::Tensor global_pose;     // (B, T, 3) axis-angle of the root
  at::Tensor neck_pose;       // (B, T, 3) head rotation about the neck joint
  at::Tensor jaw_pose;        // (B, T, 3)
  at::Tensor left_eye_pose;   // (B, T, 3)
  at::Tensor right_eye_pose;  // (B, T, 3)
};

struct FlameOutput {
  at::Tensor vertices;  // (B, T, V, 3), metres
  at::Tensor joints;    // (B, T, 5, 3), posed joint positions
};

class FlameModel {
 public:
  FlameModel() = default;

  // Reads an .npz with keys v_template (V,3), shapedirs (V,3,>=350),
  // posedirs (V,3,36) or flattened (V*3,36) / (36,V*3), J_regressor (5,V),
  // weights (V,5), kintree_table (2,5), f (F,3). Throws ethead::Error naming
  // the file and the array for a missing array, a wrong shape, a face index
  // outside [0, V) or a parent that does not precede its joint.
  static FlameModel Load(const std::string& path);
  // The same checks on arrays in memory; `origin` names them in errors.
  static FlameModel FromArrays(const io::TensorMap& arrays, const std::string& origin);
  // The arrays in the official layout (posedirs (V,3,36), float64, f int64,
  // kintree_table int64 with -1 for the root's parent), ready for WriteNpz.
  io::TensorMap ToArrays() const;

  // A copy whose working tensors live on `device` in `dtype` (kFloat or
  // kDouble); converted from the float64 originals, so no precision is lost.
  FlameModel To(c10::Device device, c10::ScalarType dtype = c10::kFloat) const;

  FlameOutput Forward(const FlameParams& params) const;
  // Skinning from rotation matrices (for networks that predict 6D rotations).
  // shape (B, S) or (B, T, S); expression (B, T, E); rotations (B, T, 5, 3, 3);
  // undefined shape or expression are zero.
  FlameOutput ForwardRotations(const at::Tensor& shape, const at::Tensor& expression,
                               const at::Tensor& rotations) const;

  int64_t num_vertices() const { return v_template_.size(0); }
  int64_t num_expression_components() const { return expr_dirs_.size(0); }
  const at::Tensor& v_template() const { return v_template_; }  // (V, 3)
  const at::Tensor& faces() const { return faces_; }            // (F, 3) int64
  const at::Tensor& parents() const { return parents_; }        // (5,) int64, root -1
  const at::Tensor& lbs_weights() const { return weights_; }    // (V, 5)
  // Joints of the template regressed with J_regressor (5, 3).
  at::Tensor TemplateJoints() const;
  c10::Device device() const { return v_template_.device(); }
  c10::ScalarType dtype() const { return v_template_.scalar_type(); }

 private:
  void Build(c10::Device device, c10::ScalarType dtype);

  io::TensorMap source_;  // validated float64 / int64 originals on the CPU
  // Working tensors (device, dtype):
  at::Tensor v_template_;     // (V, 3)
  at::Tensor v_template_cm_;  // (1, 3*V) coordinate-major
  at::Tensor shape_dirs_;     // (300, 3*V) rows are components, coordinate-major
  at::Tensor expr_dirs_;      // (E_max, 3*V)
  at::Tensor pose_dirs_;      // (36, 3*V)
  at::Tensor j_template_;     // (5, 3) = J_regressor . v_template
  at::Tensor j_shape_dirs_;   // (300, 15) = J_regressor . shape_dirs
  at::Tensor j_expr_dirs_;    // (E_max, 15)
  at::Tensor weights_;        // (V, 5)
  at::Tensor faces_;          // (F, 3) int64
  at::Tensor parents_;        // (5,) int64 on the CPU
  std::vector<int64_t> parent_list_;
};

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_FLAME_MODEL_H_
