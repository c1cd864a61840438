// The configuration of the joint speech–motion latent space (the paper's
// "Dual-Role Expressiveness Enhancement", output supervision): the motion
// encoders E_fm (face: 50 expression coefficients + the jaw's first jaw_dims
// axis-angle components) and E_hm (head: the neck rotation in 6D), each
// `depth` pre-LN Transformer blocks x `heads` heads over one window of
// `window` frames, trained contrastively (symmetric InfoNCE) against the
// frozen MASE speech encoder E_sp. configs/latent.json is the paper
// configuration (under its "model" key), configs/latent_tiny.json the one
// tests and the CPU demo use. docs/latent.md gives every value's source.
#ifndef ETHEAD_LATENT_CONFIG_H_
#define ETHEAD_LATENT_CONFIG_H_

#include <cstdint>
#include <optional>

#include "ethead/core/config.h"

namespace ethead::latent {

struct LatentConfig {
  int64_t window = 32;     // T_w frames at 25 fps (the generators' window)
  int64_t jaw_dims = 1;    // face motion = 50 expression + jaw_dims (1: pitch, 3: axis-angle)
  int64_t width = 768;     // the motion encoders' token width
  int64_t depth = 2;       // Transformer blocks per encoder (paper)
  int64_t heads = 12;      // attention heads per block (paper)
  double mlp_ratio = 4.0;  // feed-forward width = mlp_ratio * width (ViT)
  // InfoNCE temperature tau of logits cos / tau (CLIP's initial value, Wu et
  // al. 2018; the paper gives none).
  double temperature = 0.07;
  // The output dimension D, the frozen speech encoder's width, so that
  // cos(E_sp(a), E_fm(e)) is defined. null: train-latent takes it from the
  // --encoder export; a checkpoint always holds it.
  std::optional<int64_t> speech_dim;
  // A channel's standard deviation is floored at this fraction of the largest
  // one of its encoder (an unused, constant channel must not magnify small
  // errors of a generator's prediction).
  double std_floor = 0.01;
  // E_sp standardises the window's mean speech feature per channel with the
  // training frames' mean and std (frozen statistics, no trainable part)
  // before the L2 normalisation. false: the plain normalised mean.
  bool speech_standardise = true;

  int64_t face_dim() const { return 50 + jaw_dims; }
  static constexpr int64_t kHeadDim = 6;

  template <typename V>
  void Fields(V& v) {
    v("window", window);
    v("jaw_dims", jaw_dims);
    v("width", width);
    v("depth", depth);
    v("heads", heads);
    v("mlp_ratio", mlp_ratio);
    v("temperature", temperature);
    v("speech_dim", speech_dim);
    v("std_floor", std_floor);
    v("speech_standardise", speech_standardise);
  }
  // Ranges; errors name the key.
  void Validate() const;
};

}  // namespace ethead::latent

#endif  // ETHEAD_LATENT_CONFIG_H_
