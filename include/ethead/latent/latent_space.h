// The joint speech–motion latent space (paper, "Dual-Role Expressiveness
// Enhancement", output supervision; docs/latent.md):
//   E_sp(a) = normalise((mean over the window's frames of the frozen MASE
//             speech encoder's per-frame features − μ) / σ)  (B, T, D) -> (B, D)
//             (μ, σ: per-channel statistics of the training frames, frozen;
//             identity when config.speech_standardise is false)
//   E_fm(e) = the face motion encoder                      (B, T, 50 + J) -> (B, D)
//   E_hm(p) = the head motion encoder                      (B, T, 6) -> (B, D)
// all three unit-norm in the speech encoder's D dimensions, and
//   L_emo = 2 − cos(E_sp(a), E_fm(e)) − cos(E_sp(a), E_hm(p))
// averaged over the batch. A motion encoder standardises its input with the
// per-channel mean and std of the training data (buffers of the checkpoint),
// projects each frame to `width`, adds a learned position embedding, runs
// `depth` pre-LN ViT blocks (nn/vit.h, the project's attention), a final
// LayerNorm, the mean over frames and a linear map to D.
//
// Depends on core, io, nn and mase only: the generators' trainer links it.
#ifndef ETHEAD_LATENT_LATENT_SPACE_H_
#define ETHEAD_LATENT_LATENT_SPACE_H_

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>
#include <torch/nn/cloneable.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/modules/normalization.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <string>

#include "ethead/io/npy.h"
#include "ethead/latent/config.h"

namespace ethead::latent {

// One motion encoder (E_fm or E_hm). Parameters and buffers by name:
// mean, std (input_dim,) buffers, in_proj, pos (window, width), blocks.<i>.*,
// norm, out_proj.
class MotionEncoderImpl : public torch::nn::Cloneable<MotionEncoderImpl> {
 public:
  MotionEncoderImpl(const LatentConfig& config, int64_t input_dim);
  void reset() override;
  // x (B, T, input_dim) physical units, 1 <= T <= window -> (B, D) unit-norm.
  at::Tensor forward(const at::Tensor& x);
  // Sets the standardisation buffers: mean, std (input_dim,), std already floored.
  void SetStats(const at::Tensor& mean, const at::Tensor& std);

  LatentConfig config;
  int64_t input_dim;
  at::Tensor mean, std, pos;
  torch::nn::Linear in_proj{nullptr}, out_proj{nullptr};
  torch::nn::ModuleList blocks{nullptr};
  torch::nn::LayerNorm norm{nullptr};
};
TORCH_MODULE(MotionEncoder);

// E_sp: (B, T, D) per-frame speech-encoder features -> (B, D) unit-norm mean.
at::Tensor PoolSpeech(const at::Tensor& mase_frames);

// Symmetric InfoNCE (Oord et al. 2018; CLIP's symmetric form) of paired
// unit-norm embeddings a, b (B, D): logits = a bᵀ / temperature, the diagonal
// the positives; (CE(logits, i) + CE(logitsᵀ, i)) / 2 averaged over the batch.
// Returns a scalar.
at::Tensor InfoNce(const at::Tensor& a, const at::Tensor& b, double temperature);

// The fraction of rows i of `query` (B, D) whose positive key i is among the
// k most similar rows of `keys` (B, D) (ties count against): a scalar tensor,
// no host sync.
at::Tensor RetrievalTopK(const at::Tensor& query, const at::Tensor& keys, int64_t k);

// The trained latent space, frozen: no parameter requires a gradient; Face and
// Head are differentiable with respect to their inputs.
class LatentSpace {
 public:
  // An untrained space of `config` (config.speech_dim set), standardisation
  // identity; the trainer's starting point and tests'.
  LatentSpace(const LatentConfig& config, std::string encoder_fingerprint,
              c10::Device device = c10::kCPU);

  // `path`: a `train-latent` run folder (its newest checkpoint) or a
  // checkpoint folder (model.safetensors + config.json with "model" and
  // "encoder"). Errors name the file and the key or tensor.
  static LatentSpace Load(const std::string& path, c10::Device device = c10::kCPU);

  // mase_frames (B, T, D) -> (B, D) unit-norm: the frames' mean,
  // standardised with the speech statistics, normalised.
  at::Tensor Speech(const at::Tensor& mase_frames) const;
  // face (B, T, 50 + jaw_dims), physical units (expression coefficients, jaw
  // radians), 1 <= T <= window -> (B, D) unit-norm.
  at::Tensor Face(const at::Tensor& face) const;
  // head6d (B, T, 6), the neck rotation in 6D (flame/rotations.h) -> (B, D) unit-norm.
  at::Tensor Head(const at::Tensor& head6d) const;
  // L_emo: mean over the batch of 2 − cos(sp, fm) − cos(sp, hm); inputs as
  // above with the same B and T. A scalar.
  at::Tensor EmoLoss(const at::Tensor& mase_frames, const at::Tensor& face,
                     const at::Tensor& head) const;

  // The fingerprint (EncoderFingerprint) of the MASE export it was trained against.
  const std::string& encoder_fingerprint() const { return fingerprint_; }
  // Throws, naming `mase_dir`/model.safetensors and this space's source,
  // unless EncoderFingerprint(mase_dir) equals encoder_fingerprint().
  void RequireEncoder(const std::string& mase_dir) const;

  int64_t dim() const { return *config_.speech_dim; }
  int64_t face_dim() const { return config_.face_dim(); }
  int64_t window() const { return config_.window; }
  const LatentConfig& config() const { return config_; }
  c10::Device device() const { return device_; }
  // The checkpoint folder it was loaded from ("" when built in memory).
  const std::string& source() const { return source_; }

  // Sets the speech statistics μ, σ (D,), σ already floored (the trainer;
  // ignored by Speech when config.speech_standardise is false).
  void SetSpeechStats(const at::Tensor& mean, const at::Tensor& std);

  // Parameters and buffers by name: face.*, head.* (the encoders' names),
  // speech.mean, speech.std.
  io::TensorMap State() const;
  void LoadState(const io::TensorMap& state, const std::string& source);

  // The encoders themselves, for the trainer (train/latent_train.h), which
  // switches them to training and back; everyone else uses the frozen calls.
  MotionEncoder& face_encoder() { return face_; }
  MotionEncoder& head_encoder() { return head_; }
  // Freezes every parameter (requires_grad false) and sets eval mode.
  void Freeze();

 private:
  LatentConfig config_;
  std::string fingerprint_;
  c10::Device device_;
  std::string source_;
  MotionEncoder face_{nullptr}, head_{nullptr};
  at::Tensor speech_mean_, speech_std_;  // (D,) on the device
};

}  // namespace ethead::latent

#endif  // ETHEAD_LATENT_LATENT_SPACE_H_
