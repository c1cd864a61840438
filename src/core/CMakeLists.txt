configure_file(${PROJECT_SOURCE_DIR}/include/ethead/core/version.h.in
               ${PROJECT_BINARY_DIR}/include/ethead/core/version.h @ONLY)
ethead_add_component(core
  SOURCES args.cc config.cc device.cc error.cc jobs.cc logging.cc progress.cc random.cc sha256.cc
          system_info.cc
  PUBLIC_DEPS ethead_torch nlohmann_json::nlohmann_json spdlog::spdlog)
target_include_directories(ethead_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
