ethead_add_test(io_test SOURCES npy_test.cc DEPS ethead::io)
