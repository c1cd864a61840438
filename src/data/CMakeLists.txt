ethead_add_component(data
  SOURCES motion_dataset.cc protocols.cc speech_features.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio ethead::flame ethead::backbones)
