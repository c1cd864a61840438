// The smallest training configuration the trainer, pipeline and fine-tuning
// tests share: parameter-free speech features (mel + prosody), one-block
// generators of width 32 on the CPU.
#ifndef ETHEAD_TESTS_COMMON_TINY_RUN_CONFIG_H_
#define ETHEAD_TESTS_COMMON_TINY_RUN_CONFIG_H_

#include "common/test_util.h"
#include "ethead/train/trainer.h"

namespace ethead::testing {

inline train::RunConfig TinyRunConfig() {
  train::RunConfig c;
  c.model.features.content = "mel";
  c.model.features.emotion = "prosody";
  for (auto* d : {&c.model.face, &c.model.head}) {
    d->width = 32;
    d->layers = 1;
    d->heads = 2;
    d->ff_mult = 2;
  }
  c.train.batch = 4;
  c.train.device = "cpu";
  return c;
}

// The pipeline tests' model: six clips of tests/train/make_clips.py (seed 5,
// 1.0 to 3.2 s) in <dir>/data and a 3-step TinyRunConfig run of them in
// <dir>/run. Returns that run's config, to train variants on the same clips.
inline train::RunConfig MakeTinyPipelineRun(const TempDir& dir) {
  EXPECT_TRUE(Succeeded(RunPython("train/make_clips.py", dir.Path("data") + " 6 5 1.0 3.2")));
  train::RunConfig c = TinyRunConfig();
  c.train.steps = 3;
  train::TrainOptions o;
  o.data = dir.Path("data");
  o.output = dir.Path("run");
  train::Train(c, o);
  return c;
}

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_COMMON_TINY_RUN_CONFIG_H_
