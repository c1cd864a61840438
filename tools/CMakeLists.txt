add_executable(ethead ethead.cc info.cc features.cc embed.cc flame_synth.cc export.cc eval.cc prep.cc
                      synth.cc train.cc infer.cc bench.cc import.cc split.cc)
target_link_libraries(ethead PRIVATE ethead::core ethead::io ethead::audio ethead::backbones ethead::model
                                     ethead::flame ethead::metrics ethead::data
                                     ethead::train ethead::pipeline)
if(TARGET ethead_render)
  target_sources(ethead PRIVATE render.cc)
  target_link_libraries(ethead PRIVATE ethead::render)
  target_compile_definitions(ethead PRIVATE ETHEAD_WITH_RENDER=1)
endif()
target_compile_options(ethead PRIVATE -Wall -Wextra)
install(TARGETS ethead RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
