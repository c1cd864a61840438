// The smallest training configuration the trainer, pipeline and fine-tuning
// tests share: parameter-free speech features (mel + prosody), one-block
// generators of width 32 on the CPU.
#ifndef ETHEAD_TESTS_COMMON_TINY_RUN_CONFIG_H_
#define ETHEAD_TESTS_COMMON_TINY_RUN_CONFIG_H_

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

}  // namespace ethead::testing

#endif  // ETHEAD_TESTS_COMMON_TINY_RUN_CONFIG_H_
