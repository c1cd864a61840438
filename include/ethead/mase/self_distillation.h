// MASE pre-training as one module (the paper's Algorithm 1): the student and
// the teacher MaseNetwork (same architecture; the teacher an EMA of the
// student), DINO's centre, and the prosody encoder of the visual masking.
// Forward draws the masks and the modality dropout, runs both networks and
// returns the losses and the statistics as device scalars (no host sync);
// the trainer (`ethead pretrain`) owns the optimiser, the schedule and the
// checkpoints.
#ifndef ETHEAD_MASE_SELF_DISTILLATION_H_
#define ETHEAD_MASE_SELF_DISTILLATION_H_

#include <torch/nn/cloneable.h>
#include <torch/nn/pimpl.h>

#include <string>
#include <vector>

#include "ethead/io/npy.h"
#include "ethead/mase/config.h"
#include "ethead/mase/masking.h"
#include "ethead/mase/modules.h"

namespace ethead::mase {

// One training batch on the device (av::AvCache gives host tensors of this layout).
struct MaseBatch {
  at::Tensor mel;       // (B, mel_frames, n_mels) float32 log-Mel (unnormalised)
  at::Tensor saliency;  // (B, mel_frames) float32 |z(log F0)|, 0 on unvoiced frames
  at::Tensor frames;    // (B, window_frames, 3, H, W) uint8 RGB face crops at 25 fps
  // Data parallel: the rows of the global batch these are (masking.h); the
  // masks and the modality dropout are drawn for the whole global batch.
  BatchShard shard;
};

// All device scalars (0-dim tensors): read them at a logging cadence only.
struct MaseStepOutput {
  at::Tensor loss;             // reg_weight L_reg + cls_weight L_cls + prosody_weight L_prosody
  at::Tensor reg;              // L_reg
  at::Tensor cls;              // L_cls
  at::Tensor prosody;          // the prosody encoder's InfoNCE (0 without emotion visual masking)
  at::Tensor teacher_entropy;  // mean entropy (nats) of the teacher's distributions
  at::Tensor centre_norm;      // ||centre||_2
  at::Tensor prototypes_used;  // distinct argmax of the teacher's distribution in the batch
  at::Tensor audio_masked_fraction;  // masked audio patches / all
  at::Tensor visual_ratio;           // masked visual tokens / all (0 without the visual branch)
  at::Tensor student_dropped;        // fraction of samples whose student saw placeholders
};

class SelfDistillationImpl : public torch::nn::Cloneable<SelfDistillationImpl> {
 public:
  explicit SelfDistillationImpl(MaseConfig config);
  void reset() override;

  // Masks and modality dropout use the device's default generator (so a
  // trainer's saved generator state makes a resumed run bit-exact). In
  // training mode the batch's mean teacher output is kept for UpdateTeacher
  // (batch_centre: a data-parallel trainer averages it over the processes).
  MaseStepOutput Forward(const MaseBatch& batch, int64_t step, int64_t total_steps);
  // After the optimiser step: the teacher EMA (momentum EmaMomentum(step)) and
  // DINO's centre EMA with the last Forward's batch mean. Under NoGrad.
  void UpdateTeacher(int64_t step, int64_t total_steps);
  // What the optimiser owns: the student's trainable parameters and the
  // prosody encoder's.
  std::vector<at::Tensor> StudentParameters();

  // Every parameter and buffer by name (student.*, teacher.*, prosody_encoder.*,
  // centre), for checkpoints; LoadState needs exactly these names and shapes
  // (errors name `source` and the tensor).
  io::TensorMap State() const;
  void LoadState(const io::TensorMap& state, const std::string& source);

  const MaseConfig& config() const { return config_; }

  MaseConfig config_;
  MaseNetwork student{nullptr}, teacher{nullptr};
  ProsodyEncoder prosody_encoder{nullptr};
  at::Tensor centre;        // (head.out_dim,) buffer
  at::Tensor batch_centre;  // (head.out_dim,) the last training Forward's teacher mean

 private:
  // Per-sample Bernoulli(modality_dropout) (B,) bool on `device`; undefined when 0.
  at::Tensor DrawDropout(int64_t batch, const at::TensorOptions& options,
                         const BatchShard& shard) const;
};
TORCH_MODULE(SelfDistillation);

}  // namespace ethead::mase

#endif  // ETHEAD_MASE_SELF_DISTILLATION_H_
