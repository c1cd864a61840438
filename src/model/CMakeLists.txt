ethead_add_component(model
  SOURCES motion_stats.cc speech_features.cc talking_head_model.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio ethead::flame ethead::diffusion
              ethead::mase
  PRIVATE_DEPS ethead::backbones)
