# The full ETHead (input enhancement, L_emo, emotion none, ablate).
ethead_add_test(ethead_full_test SOURCES ethead_test.cc
                DEPS ethead::train ethead::latent ethead::mase ethead::io)
add_test(NAME ethead.ablate_paired
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/ablate_paired_test.py
                 ${PROJECT_SOURCE_DIR}/scripts/ablate_paired.py)
# bench/trace_summary.py (the GPU profile tables of docs/mase-training.md).
add_test(NAME bench.trace_summary
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/trace_summary_test.py
                 ${PROJECT_SOURCE_DIR}/bench/trace_summary.py)
