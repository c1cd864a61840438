ethead_add_component(nn
  SOURCES attention.cc blocks.cc transformer.cc vit.cc
  PUBLIC_DEPS ethead::core)
