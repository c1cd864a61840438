ethead_add_component(diffusion
  SOURCES schedule.cc
  PUBLIC_DEPS ethead::core)
