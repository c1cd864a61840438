ethead_add_test(data_test SOURCES protocols_test.cc DEPS ethead::data)
if(ETHEAD_WITH_ESPEAK)
  ethead_add_test(synthetic_corpus_test SOURCES synthetic_corpus_test.cc visemes_test.cc
                  DEPS ethead::data ethead::audio ethead::flame)
endif()
if(TARGET ethead_video AND ETHEAD_WITH_ESPEAK AND ETHEAD_WITH_RENDER)
  # corpus videos -> prep av -> AvCache: needs the renderer, the corpus and the video reader.
  ethead_add_test(av_cache_test SOURCES av_cache_test.cc
                  DEPS ethead::data ethead::flame ethead::io ethead::audio ethead::render)
  add_dependencies(av_cache_test ethead)
  target_compile_definitions(av_cache_test PRIVATE ETHEAD_CLI="$<TARGET_FILE:ethead>")
endif()
