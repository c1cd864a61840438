ethead_add_test(latent_test SOURCES latent_space_test.cc DEPS ethead::latent ethead::mase ethead::io)
# The CLI end to end: tiny train-latent, kill -9 and --resume, eval --latent, bad input.
ethead_add_test(train_latent_test SOURCES train_latent_test.cc
                DEPS ethead::latent ethead::mase ethead::io)
add_dependencies(train_latent_test ethead)
target_compile_definitions(train_latent_test PRIVATE ETHEAD_CLI="$<TARGET_FILE:ethead>")
