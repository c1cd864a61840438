ethead_add_test(model_test SOURCES model_test.cc DEPS ethead::model ethead::audio)
