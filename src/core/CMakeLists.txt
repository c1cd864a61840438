configure_file(${PROJECT_SOURCE_DIR}/include/ethead/core/version.h.in
               ${PROJECT_BINARY_DIR}/include/ethead/core/version.h @ONLY)
ethead_add_component(core
  SOURCES args.cc config.cc device.cc error.cc jobs.cc logging.cc progress.cc random.cc sha256.cc
          system_info.cc
  PUBLIC_DEPS ethead_torch nlohmann_json::nlohmann_json spdlog::spdlog)
target_include_directories(ethead_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
# The commit the build was made from (core/system_info.h), refreshed at every build.
set(_build_info ${PROJECT_BINARY_DIR}/generated/ethead_build_info.h)
add_custom_target(ethead_build_info
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${_build_info}
          -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${_build_info}
  COMMENT "ethead: the source tree's commit")
add_dependencies(ethead_core ethead_build_info)
target_include_directories(ethead_core PRIVATE ${PROJECT_BINARY_DIR}/generated)
