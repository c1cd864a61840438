ethead_add_component(train
  SOURCES autocast.cc distributed.cc optimizer.cc talking_head_model.cc trainer.cc
  PUBLIC_DEPS ethead::data ethead::diffusion ethead::metrics ethead::flame)
