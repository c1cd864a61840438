// The training losses of the two generators (paper, "Training Losses"):
//   L = L_base + λ_vtx L_FM^vtx + λ_vel L_FM^vel + λ_acc L_FM^acc
//             + λ_pos L_HM^pos + λ_hvel L_HM^vel + λ_hacc L_HM^acc  [+ extra terms]
// L_base is the squared error of the motion parameters; the face terms act
// on FLAME vertices at zero head pose (position, velocity, and the
// acceleration of the prediction as a smoothness term); the head terms are
// the geodesic angle between rotation matrices and the same velocity and
// acceleration terms on the matrices. Every term is a mean over the real
// (unpadded) frames; a difference term uses frames whose neighbours are real.
// Plug-in point 2: `extra` terms (the latent-space output supervision L_emo
// of a later stage) are added with their own weights.
#ifndef ETHEAD_DIFFUSION_LOSSES_H_
#define ETHEAD_DIFFUSION_LOSSES_H_

#include <ATen/core/Tensor.h>

#include <functional>
#include <map>
#include <string>

namespace ethead::diffusion {

struct LossWeights {
  double base = 1.0;
  double fm_vtx = 2e6, fm_vel = 1e7, fm_acc = 1e5;  // paper, "Implementation Details"
  double hm_pos = 0.5, hm_vel = 50.0, hm_acc = 5.0;
  template <typename V>
  void Fields(V& v) {
    v("base", base);
    v("fm_vtx", fm_vtx);
    v("fm_vel", fm_vel);
    v("fm_acc", fm_acc);
    v("hm_pos", hm_pos);
    v("hm_vel", hm_vel);
    v("hm_acc", hm_acc);
  }
  void Validate() const;
};

// Mean of (pred − target)² over the elements of real frames: pred, target
// (B, L, ...), mask (B, L) (1 / true = real frame). Undefined mask = all real.
// `count`, when given, replaces Σ mask as the number of real frames.
at::Tensor MaskedMse(const at::Tensor& pred, const at::Tensor& target, const at::Tensor& mask,
                     const at::Tensor& count = {});

// Frame masks of the k-th temporal difference: (B, L − k), real where all
// k + 1 frames it spans are real.
at::Tensor DifferenceMask(const at::Tensor& mask, int64_t k);

// The acceleration term of the paper, ‖x_{t+2} − 2x_{t+1} + x_t‖² averaged
// over the frame triples whose three frames are all real: L_FM^acc of the
// vertices and L_HM^acc of the rotation matrices. x (B, L, ...), mask (B, L).
at::Tensor AccelerationEnergy(const at::Tensor& x, const at::Tensor& mask,
                              const at::Tensor& count = {});

// The named terms, unweighted, and their weighted sum under "total".
using LossTerms = std::map<std::string, at::Tensor>;

// vertices (B, L, V, 3) of ground truth and prediction at zero head pose;
// R, R_hat (B, L, 3, 3) head rotations; params, params_hat (B, L, D) the
// motion parameters L_base compares; mask (B, L) or undefined.
//
// Data-parallel training: every masked mean divides by a count of real frames
// (frames, consecutive pairs, triples), which differs between the shards of a
// batch. `reduce_counts` maps this process's counts (3,) to the mean count
// over the processes (all-reduced sum / world), so that averaging the shards'
// gradients gives exactly the gradient of the whole batch's loss.
using CountReducer = std::function<at::Tensor(const at::Tensor&)>;
LossTerms TalkingHeadLosses(const at::Tensor& params, const at::Tensor& params_hat,
                            const at::Tensor& vertices, const at::Tensor& vertices_hat,
                            const at::Tensor& R, const at::Tensor& R_hat, const at::Tensor& mask,
                            const LossWeights& weights,
                            const std::map<std::string, std::pair<double, at::Tensor>>& extra = {},
                            const CountReducer& reduce_counts = {});

}  // namespace ethead::diffusion

#endif  // ETHEAD_DIFFUSION_LOSSES_H_
