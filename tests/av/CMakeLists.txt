if(TARGET ethead_video AND TARGET ethead_synth AND ETHEAD_WITH_RENDER)
  # corpus videos -> prep av -> AvCache: needs the renderer, the corpus and the video reader.
  ethead_add_test(av_cache_test SOURCES av_cache_test.cc
                  DEPS ethead::av ethead::synth ethead::flame ethead::io ethead::audio ethead::render)
  add_dependencies(av_cache_test ethead)
  target_compile_definitions(av_cache_test PRIVATE ETHEAD_CLI="$<TARGET_FILE:ethead>")
endif()
