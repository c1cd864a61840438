# The full ETHead (input enhancement, L_emo, emotion none, ablate).
ethead_add_test(ethead_full_test SOURCES ethead_test.cc
                DEPS ethead::train ethead::latent ethead::mase ethead::io)
