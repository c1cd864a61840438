ethead_add_component(diffusion
  SOURCES denoiser.cc generator.cc schedule.cc
  PUBLIC_DEPS ethead::nn)
