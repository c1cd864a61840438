// Pre-training of MASE, the motion-aligned speech encoder (paper, "Joint
// Audio-Visual Self-Distillation", Algorithm 1): the facade behind
// `ethead pretrain`.
//
// One step draws a batch of audio-visual windows from an `ethead prep av`
// cache (av/av_cache.h), runs mase::SelfDistillation's Forward (masks,
// student and teacher, L_reg + L_cls + the prosody encoder's loss), one AdamW
// step on the student's parameters with global-norm clipping, and the
// teacher's EMA update. bf16 autocast on CUDA. The run folder is RunFolder's
// (train/run_folder.h): config.json, log.jsonl (every `log_every` steps the
// window's mean losses, teacher entropy, centre norm, prototypes in use, mask
// statistics, learning rate, gradient norm and clips/s; the device is read
// only then), checkpoints/step_<N> with the student, teacher, centre,
// prosody encoder, optimiser, sampler position and generator states, so
// `resume` continues bit for bit. docs/mase-training.md.
#ifndef ETHEAD_TRAIN_PRETRAIN_H_
#define ETHEAD_TRAIN_PRETRAIN_H_

#include <string>

#include "ethead/core/config.h"
#include "ethead/mase/config.h"
#include "ethead/train/loop.h"
#include "ethead/train/optimizer.h"

namespace ethead::train {

// The "train" section of configs/mase*.json. The paper gives AdamW, lr 1e-4
// and batch 64; the rest is DINO's (Caron et al. 2021), the method the paper
// builds on: weight decay 0.04, gradient clipping at norm 3.0, a linear
// warm-up (DINO: 10 of 100 epochs, here 10% of the steps) then cosine decay.
struct PretrainLoopConfig : LoopConfig {
  PretrainLoopConfig() {
    steps = 100000;
    optimizer = DefaultOptimizer();
  }
  bool bf16 = true;  // autocast to bfloat16 on CUDA (CPU runs stay float32)
  template <typename V>
  void Fields(V& v) {
    LoopConfig::Fields(v);
    v("bf16", bf16);
  }
  void Validate() const;
  static OptimizerConfig DefaultOptimizer();
};

// configs/mase.json: {"model": <mase::MaseConfig>, "train": <PretrainLoopConfig>}.
struct PretrainConfig {
  mase::MaseConfig model;
  PretrainLoopConfig train;
  template <typename V>
  void Fields(V& v) {
    v("model", model);
    v("train", train);
  }
};

// RunOptions (output, resume, distributed) and the cache.
struct PretrainOptions : RunOptions {
  std::string data;  // `ethead prep av` cache folder
};

// Runs (or resumes) a pre-training run; throws ethead::Error naming the
// cache, the run folder or the config key on bad input. With
// options.distributed every process draws its rows of each global batch, the
// masks and modality dropout are drawn for the whole batch (mase::BatchShard),
// DINO's centre follows the global batch's mean: a run over N processes
// computes what one process computes with the whole batch.
RunResult Pretrain(const PretrainConfig& config, const PretrainOptions& options);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_PRETRAIN_H_
