ethead_add_test(audio_mel_test SOURCES mel_test.cc DEPS ethead::audio)
ethead_add_test(audio_f0_test SOURCES f0_synthetic_test.cc DEPS ethead::audio)
ethead_add_test(audio_f0_praat_test SOURCES f0_praat_test.cc DEPS ethead::audio ethead::sndfile)
ethead_add_test(audio_decode_test SOURCES decode_test.cc DEPS ethead::audio)
