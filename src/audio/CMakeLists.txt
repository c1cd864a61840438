ethead_add_component(audio
  SOURCES decode.cc media.cc stream_resample.cc write.cc mel.cc f0.cc saliency.cc features.cc features_npz.cc
  PUBLIC_DEPS ethead::core ethead::io
  PRIVATE_DEPS ethead::sndfile ethead::soxr ethead::fftw3f)
