# The generators' datasets: clip folders of FLAME motion and speech
# (motion_dataset), the paper's protocols (names, labels, splits) and the
# split folders `ethead split` writes.
ethead_add_component(data
  SOURCES protocols.cc motion_dataset.cc split_sets.cc
  PUBLIC_DEPS ethead::core ethead::io ethead::audio ethead::flame ethead::backbones ethead::model)
