# Benchmarks: executables that print timings (not tests). What each one measures and how to run
# it: bench/README.md.
add_executable(audio_bench audio_bench.cc)
target_link_libraries(audio_bench PRIVATE ethead::audio ethead::sndfile)
target_compile_definitions(audio_bench PRIVATE ETHEAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                           ETHEAD_PYTHON="${ETHEAD_PYTHON}")
# Speed and full-size parity of the speech backbones. See docs/backbones.md.
add_executable(backbones_bench backbones_bench.cc)
target_link_libraries(backbones_bench PRIVATE ethead::backbones)
# FLAME skinning speed on the CPU or a GPU. See docs/flame.md.
add_executable(flame_lbs_bench lbs_bench.cc)
target_link_libraries(flame_lbs_bench PRIVATE ethead::flame)
# MASE pre-training step speed, memory and MFU. See docs/mase.md.
add_executable(mase_bench mase_bench.cc)
target_link_libraries(mase_bench PRIVATE ethead::mase ethead::train)
# Training steps per second of the generators for a run config. See docs/ethead.md.
add_executable(train_bench train_bench.cc)
target_link_libraries(train_bench PRIVATE ethead::train ethead::latent ethead::mase ethead::backbones ethead::audio
                                          ethead::flame)
# The probe of MASE's pooled features (emotion, motion energy; held-out speaker). See
# docs/mase-training.md.
add_executable(mase_probe mase_probe.cc)
target_link_libraries(mase_probe PRIVATE ethead::mase ethead::data ethead::flame)
