ethead_add_test(synthetic_corpus_test SOURCES synthetic_corpus_test.cc visemes_test.cc
                DEPS ethead::synth ethead::data ethead::audio ethead::flame)
