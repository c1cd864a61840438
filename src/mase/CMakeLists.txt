# mase: the motion-aligned speech encoder (docs/mase.md). Its dependencies stop
# at nn: the speech encoder links alone, without train, diffusion, model or
# pipeline (tests/mase checks the link line).
ethead_add_component(mase
  SOURCES config.cc modules.cc masking.cc losses.cc self_distillation.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio ethead::nn)
