set(_data_sources protocols.cc)
set(_data_private_deps)
if(ETHEAD_WITH_ESPEAK)
  # The synthetic corpus: speech from libespeak-ng, motion for the FLAME model.
  list(APPEND _data_sources visemes.cc speech_synth.cc synthetic_corpus.cc)
  list(APPEND _data_private_deps ethead::espeak_ng)
endif()
ethead_add_component(data
  SOURCES ${_data_sources} motion_dataset.cc tracker_import.cc layouts.cc split_sets.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio ethead::flame ethead::backbones ethead::model
  PRIVATE_DEPS ${_data_private_deps})
if(ETHEAD_WITH_ESPEAK)
  target_compile_definitions(ethead_data PUBLIC ETHEAD_WITH_ESPEAK=1)
endif()
