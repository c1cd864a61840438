ethead_add_test(data_test SOURCES protocols_test.cc DEPS ethead::data)
if(ETHEAD_WITH_ESPEAK)
  ethead_add_test(synthetic_corpus_test SOURCES synthetic_corpus_test.cc visemes_test.cc
                  DEPS ethead::data ethead::audio ethead::flame)
endif()
