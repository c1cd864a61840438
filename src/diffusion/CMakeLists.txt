ethead_add_component(diffusion
  SOURCES denoiser.cc schedule.cc
  PUBLIC_DEPS ethead::nn)
