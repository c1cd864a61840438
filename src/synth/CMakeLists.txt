# The synthetic corpus of `ethead synth`: speech from libespeak-ng, visemes,
# and FLAME motion built from them by documented rules (docs/synthetic-corpus.md).
ethead_add_component(synth
  SOURCES visemes.cc speech_synth.cc synthetic_corpus.cc
  PUBLIC_DEPS ethead::core ethead::flame
  PRIVATE_DEPS ethead::io ethead::audio ethead::data ethead::espeak_ng)
# Commands built with the corpus generator (tools/synth.cc) see it.
target_compile_definitions(ethead_synth PUBLIC ETHEAD_WITH_ESPEAK=1)
