ethead_add_test(diffusion_test SOURCES schedule_test.cc denoiser_test.cc generator_test.cc losses_test.cc DEPS ethead::diffusion ethead::io)
