add_executable(ethead ethead.cc info.cc features.cc embed.cc flame_synth.cc export.cc eval.cc prep.cc
                      synth.cc train.cc pretrain.cc export_encoder.cc
                      infer.cc bench.cc masks.cc prep_av.cc import.cc split.cc ablate.cc)
target_link_libraries(ethead PRIVATE ethead::core ethead::io ethead::audio ethead::backbones ethead::model
                                     ethead::flame ethead::metrics ethead::data
                                     ethead::train ethead::pipeline ethead::mase)
if(TARGET ethead_render)
  target_sources(ethead PRIVATE render.cc)
  target_link_libraries(ethead PRIVATE ethead::render)
  target_compile_definitions(ethead PRIVATE ETHEAD_WITH_RENDER=1)
endif()
if(TARGET ethead_video)
  # Only the file that needs it, so the other commands' objects stay as they are.
  set_source_files_properties(prep_av.cc PROPERTIES COMPILE_DEFINITIONS ETHEAD_WITH_VIDEO=1)
endif()
target_compile_options(ethead PRIVATE -Wall -Wextra)
install(TARGETS ethead RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
