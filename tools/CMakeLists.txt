add_executable(ethead ethead.cc info.cc features.cc embed.cc)
target_link_libraries(ethead PRIVATE ethead::core ethead::io ethead::audio ethead::backbones)
target_compile_options(ethead PRIVATE -Wall -Wextra)
install(TARGETS ethead RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
