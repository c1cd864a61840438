ethead_add_component(data
  SOURCES protocols.cc
  PUBLIC_DEPS ethead::core)
