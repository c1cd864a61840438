# Face-tracker outputs (SMIRK, EMOCA/DECA, SPECTRE) into training clips: one
# clip (tracker_import) and a dataset's whole tree (layouts; docs/real-data.md).
ethead_add_component(tracking
  SOURCES tracker_import.cc layouts.cc
  PUBLIC_DEPS ethead::core ethead::flame
  PRIVATE_DEPS ethead::io ethead::audio ethead::backbones ethead::data)
