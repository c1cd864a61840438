// Training of the joint speech–motion latent space (paper, "Dual-Role
// Expressiveness Enhancement"; docs/latent.md): the facade behind
// `ethead train-latent`.
//
// The frozen MASE speech encoder (an `ethead export-encoder` folder) encodes
// every clip of --data once (per-frame 25 fps features, kept in memory). One
// step draws `batch` windows of `window` frames uniformly over every window
// position of every clip (a function of (seed, step) only), pools the speech
// features of each window (E_sp), encodes the face and head motion of the
// same frames (E_fm, E_hm) and minimises
//   InfoNCE(E_sp, E_fm) + InfoNCE(E_sp, E_hm)
// (symmetric, the other windows of the batch the negatives) with AdamW and
// global-norm clipping. The run folder is RunFolder's (train/run_folder.h):
// config.json, log.jsonl (every `log_every` steps the losses, the in-batch
// speech→motion top-1 accuracy, lr, gradient norm, windows/s; with --val,
// every `val_every` steps and at the end the held-out retrieval top-1 and
// top-5 among groups of 64 windows against chance), checkpoints/step_<N>
// with the encoders, their input statistics, the optimiser and the step, so
// `resume` continues bit for bit. A checkpoint's config.json adds
// "encoder": {"fingerprint", "dir"}: latent::LatentSpace::Load reads it, and
// a resumed run refuses another encoder.
#ifndef ETHEAD_TRAIN_LATENT_TRAIN_H_
#define ETHEAD_TRAIN_LATENT_TRAIN_H_

#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/latent/config.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/train/loop.h"
#include "ethead/train/optimizer.h"

namespace ethead::train {

// The "train" section of configs/latent*.json. The paper gives batch 64 and
// "approximately 3 hours"; the optimiser is the generators' (AdamW, lr 1e-4,
// warm-up, cosine decay), the steps a choice (docs/latent.md).
struct LatentLoopConfig : LoopConfig {
  LatentLoopConfig() {
    steps = 20000;
    optimizer = DefaultOptimizer();
  }
  int64_t val_every = 1000;     // with --val; the last step always validates
  int64_t val_candidates = 64;  // windows per retrieval group (the batch)
  template <typename V>
  void Fields(V& v) {
    LoopConfig::Fields(v);
    v("val_every", val_every);
    v("val_candidates", val_candidates);
  }
  void Validate() const;
  static OptimizerConfig DefaultOptimizer();
};

// configs/latent.json: {"model": <latent::LatentConfig>, "train": <LatentLoopConfig>}.
struct LatentTrainConfig {
  latent::LatentConfig model;
  LatentLoopConfig train;
  template <typename V>
  void Fields(V& v) {
    v("model", model);
    v("train", train);
  }
};

// RunOptions (output, resume, distributed) and the inputs.
struct LatentTrainOptions : RunOptions {
  std::string encoder;  // `ethead export-encoder` folder (the frozen E_sp)
  std::string data;     // 3D clip folder (<clip>.npz beside <clip>.wav), as `ethead train` reads
  std::string val;      // optional held-out clip folder: retrieval figures
};

// Runs (or resumes) a train-latent run; throws ethead::Error naming the
// folder, the file or the config key on bad input, before the run folder is
// touched where it can. With options.distributed each process encodes its
// rows of every global batch and InfoNCE runs over the gathered batch: the
// same loss and update as one process on the whole batch.
RunResult TrainLatent(const LatentTrainConfig& config, const LatentTrainOptions& options);

// Every clip of `root` as the latent space sees it: the motion in physical
// units and the speech encoder's per-frame features, cut to a common length
// (the two may differ by one frame; more is an error naming the files).
struct LatentClip {
  std::string name;
  at::Tensor face;    // (T, 50 + jaw_dims)
  at::Tensor head;    // (T, 6)
  at::Tensor speech;  // (T, D)
};
std::vector<LatentClip> LoadLatentClips(const std::string& root, const mase::SpeechEncoder& encoder,
                                        int64_t jaw_dims);

// Held-out retrieval: every non-overlapping window of `clips` (starts 0, W,
// 2W, ...), shuffled with a fixed seed and cut into groups of `candidates`
// (8 rounds, 8 partitions, averaged); within each group each window's speech
// retrieves among the group's motion (cos_pos: the mean cosine of the pairs,
// cos_neg: of the other pairs of a group).
// {"windows", "groups", "rounds", "candidates", "chance_top1", "chance_top5",
//  "face": {"top1", "top5", "cos_pos", "cos_neg"}, "head": {...}}.
// Throws when the clips hold fewer than `candidates` windows.
Json EvaluateRetrieval(const latent::LatentSpace& space, const std::vector<LatentClip>& clips,
                       int64_t candidates);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_LATENT_TRAIN_H_
