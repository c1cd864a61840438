ethead_add_test(audio_mel_test SOURCES mel_test.cc DEPS ethead::audio)
