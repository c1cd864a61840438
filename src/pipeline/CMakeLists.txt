ethead_add_component(pipeline
  SOURCES talking_head.cc
  PUBLIC_DEPS ethead::train)
