ethead_add_component(diffusion
  SOURCES denoiser.cc generator.cc graphed_step.cc losses.cc schedule.cc
  PUBLIC_DEPS ethead::nn ethead::flame)
