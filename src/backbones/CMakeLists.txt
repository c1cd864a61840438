ethead_add_component(backbones
  SOURCES align.cc embed.cc emotion2vec.cc wavlm.cc weights_util.cc
  PUBLIC_DEPS ethead::core ethead::io ethead_torch)
