# libFuzzer harnesses, one executable fuzz_<target> per reader (docs/fuzzing.md).
# Built only with -DETHEAD_FUZZ=ON (cmake/sanitize.cmake); run with scripts/fuzz.sh.
add_library(ethead_fuzz_util STATIC fuzz_util.cc)
target_link_libraries(ethead_fuzz_util PUBLIC ethead::core)

function(ethead_add_fuzzer name)
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_link_libraries(fuzz_${name} PRIVATE ethead_fuzz_util ${ARGN})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endfunction()

ethead_add_fuzzer(wav ethead::audio)
ethead_add_fuzzer(npy ethead::io)
ethead_add_fuzzer(npz ethead::io)
ethead_add_fuzzer(safetensors ethead::io)
ethead_add_fuzzer(config ethead::audio)
ethead_add_fuzzer(flame_model ethead::flame)
ethead_add_fuzzer(checkpoint ethead::io)
ethead_add_fuzzer(sequence ethead::flame)

# Readers of component data, built from their own sources so that the fuzz
# build does not compile the LibTorch-heavy rest of data (model, backbones):
# the audio-visual cache (core + io) and the tracker import (audio + flame,
# and the 25 fps frame count of backbones/align).
ethead_add_fuzzer(av_cache ethead::io ethead::flame)
target_sources(fuzz_av_cache PRIVATE ${PROJECT_SOURCE_DIR}/src/av/av_cache.cc)
ethead_add_fuzzer(tracker ethead::audio ethead::flame)
target_sources(fuzz_tracker PRIVATE ${PROJECT_SOURCE_DIR}/src/tracking/tracker_import.cc
                                    ${PROJECT_SOURCE_DIR}/src/backbones/align.cc)
