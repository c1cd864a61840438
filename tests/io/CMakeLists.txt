ethead_add_test(io_test SOURCES npy_test.cc safetensors_test.cc checkpoint_test.cc file_util_test.cc
                        tensorboard_test.cc
                DEPS ethead::io)
