ethead_add_test(data_test SOURCES protocols_test.cc DEPS ethead::data)
