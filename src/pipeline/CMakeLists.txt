ethead_add_component(pipeline
  SOURCES benchmark.cc file_batches.cc speech_embedder.cc talking_head.cc streaming.cc stream_session.cc
  PUBLIC_DEPS ethead::model
  PRIVATE_DEPS ethead::audio ethead::backbones)
