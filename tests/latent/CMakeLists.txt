ethead_add_test(latent_test SOURCES latent_space_test.cc DEPS ethead::latent ethead::mase ethead::io)
