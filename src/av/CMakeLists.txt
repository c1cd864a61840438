# The audio-visual cache MASE trains on (docs/mase-data.md): its reader and
# window sampler, and, where the video reader is built, `ethead prep av`'s writer.
set(_av_sources av_cache.cc)
set(_av_public_deps ethead::core)
if(TARGET ethead_video)
  list(APPEND _av_sources av_prep.cc)
  list(APPEND _av_public_deps ethead::audio ethead::video)
endif()
ethead_add_component(av
  SOURCES ${_av_sources}
  PUBLIC_DEPS ${_av_public_deps}
  PRIVATE_DEPS ethead::io ethead::flame ethead::backbones ethead::data)
