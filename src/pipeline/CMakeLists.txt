ethead_add_component(pipeline
  SOURCES talking_head.cc streaming.cc
  PUBLIC_DEPS ethead::model
  PRIVATE_DEPS ethead::audio ethead::backbones)
