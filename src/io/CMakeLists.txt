ethead_add_component(io
  SOURCES checkpoint.cc file_util.cc npy.cc safetensors.cc state_dict.cc tensor_checks.cc
          tensorboard.cc
  PUBLIC_DEPS ethead::core
  PRIVATE_DEPS ethead::zip)
