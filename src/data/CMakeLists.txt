set(_data_sources protocols.cc av_cache.cc)
set(_data_public_deps)
set(_data_private_deps)
if(ETHEAD_WITH_ESPEAK)
  # The synthetic corpus: speech from libespeak-ng, motion for the FLAME model.
  list(APPEND _data_sources visemes.cc speech_synth.cc synthetic_corpus.cc)
  list(APPEND _data_private_deps ethead::espeak_ng)
endif()
if(TARGET ethead_video)
  # `ethead prep av`: the audio-visual cache writer reads video.
  list(APPEND _data_sources av_prep.cc)
  list(APPEND _data_public_deps ethead::video)
endif()
ethead_add_component(data
  SOURCES ${_data_sources} motion_dataset.cc tracker_import.cc layouts.cc split_sets.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio ethead::flame ethead::backbones ethead::model
              ${_data_public_deps}
  PRIVATE_DEPS ${_data_private_deps})
if(ETHEAD_WITH_ESPEAK)
  target_compile_definitions(ethead_data PUBLIC ETHEAD_WITH_ESPEAK=1)
endif()
