ethead_add_test(core_test SOURCES config_args_test.cc config_test.cc core_test.cc DEPS ethead::core ethead::io)
