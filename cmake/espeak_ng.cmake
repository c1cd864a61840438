# libespeak-ng: speech synthesis with phoneme events for the synthetic corpus
# (`ethead synth`; Debian packages libespeak-ng-dev and espeak-ng-data).
# Optional: without it the corpus generator is not built and `ethead synth`
# says so (the CUDA build host does not vendor it; generate corpora here).
option(ETHEAD_WITH_ESPEAK "Build the synthetic corpus generator (needs libespeak-ng)" ON)
if(ETHEAD_WITH_ESPEAK)
  find_path(ESPEAK_NG_INCLUDE_DIR espeak-ng/speak_lib.h)
  find_library(ESPEAK_NG_LIBRARY NAMES espeak-ng)
  if(ESPEAK_NG_INCLUDE_DIR AND ESPEAK_NG_LIBRARY)
    add_library(ethead::espeak_ng UNKNOWN IMPORTED)
    set_target_properties(ethead::espeak_ng PROPERTIES IMPORTED_LOCATION "${ESPEAK_NG_LIBRARY}"
                          INTERFACE_INCLUDE_DIRECTORIES "${ESPEAK_NG_INCLUDE_DIR}")
  else()
    message(STATUS "ethead: libespeak-ng not found, synthetic corpus generator disabled")
    set(ETHEAD_WITH_ESPEAK OFF)
  endif()
endif()
message(STATUS "ethead: synthetic corpus (espeak-ng) ${ETHEAD_WITH_ESPEAK}")
