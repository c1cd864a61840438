ethead_add_component(diffusion
  SOURCES denoiser.cc generator.cc losses.cc schedule.cc
  PUBLIC_DEPS ethead::nn ethead::flame)
