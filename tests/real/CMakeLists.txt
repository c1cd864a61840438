# Real-data import (docs/real-data.md): the signal filters against scipy, the
# tracker round trip on known motion, and the dataset layouts through
# `ethead import`, `ethead split` and `ethead train`.
ethead_add_test(real_motion_filters_test SOURCES motion_filters_test.cc DEPS ethead::flame)
# The fakes are made from the synthetic corpus (espeak-ng); the layouts need the ffmpeg CLI
# for their videos and AAC audio.
find_program(ETHEAD_FFMPEG ffmpeg)
if(ETHEAD_WITH_ESPEAK)
  # One corpus (60 clips, ~20 s to make) for both tests.
  set(_corpus ${CMAKE_CURRENT_BINARY_DIR}/corpus)
  add_test(NAME real.corpus COMMAND $<TARGET_FILE:ethead> synth --output ${_corpus} --speakers 1
                                    --sentences 2 --quiet)
  set_tests_properties(real.corpus PROPERTIES FIXTURES_SETUP real_corpus)
  add_test(NAME real.roundtrip
           COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/roundtrip_test.py $<TARGET_FILE:ethead>
                   ${PROJECT_SOURCE_DIR} ${_corpus})
  set_tests_properties(real.roundtrip PROPERTIES PASS_REGULAR_EXPRESSION "roundtrip_test: ok"
                       ENVIRONMENT "ETHEAD_LOG_LEVEL=warn" FIXTURES_REQUIRED real_corpus)
endif()
if(ETHEAD_WITH_ESPEAK AND ETHEAD_FFMPEG)
  add_test(NAME real.layouts
           COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/layouts_test.py $<TARGET_FILE:ethead>
                   ${PROJECT_SOURCE_DIR} ${_corpus})
  set_tests_properties(real.layouts PROPERTIES PASS_REGULAR_EXPRESSION "layouts_test: ok"
                       ENVIRONMENT "ETHEAD_LOG_LEVEL=warn" FIXTURES_REQUIRED real_corpus)
endif()
