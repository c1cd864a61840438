cmake_minimum_required(VERSION 3.22)
project(ethead VERSION 0.1.0 LANGUAGES CXX)

# ethead: speech-driven 3D facial animation and head motion (ETHead), on LibTorch.
# One library target per component under src/<component>, the CLI under tools/.

option(ETHEAD_BUILD_TESTS "Build the test suite" ON)
option(ETHEAD_BUILD_BENCHMARKS "Build the benchmark executables under bench/" ON)
option(ETHEAD_WITH_OPENCV "Build the preview-video encoder (needs OpenCV)" ON)
option(BUILD_SHARED_LIBS "Build the component libraries as shared libraries" ON)
option(ETHEAD_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
set(ETHEAD_PYTHON "/usr/bin/python3" CACHE FILEPATH
    "Python with numpy/scipy/torch/torchaudio used by tests as an independent reference")
set(ETHEAD_VENDOR_DIR "" CACHE PATH
    "Prefix of Debian packages unpacked by tools/vendor_gpu_deps.sh (the CUDA build host)")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
include(vendor)        # must come first: extends the search prefixes
include(torch)
include(eigen)
include(sndfile)
include(soxr)
include(fftw)
include(nlohmann_json)
include(spdlog)
include(libzip)
include(opencv)
include(opengl)
include(ethead_component)

add_subdirectory(src/core)
add_subdirectory(src/io)
add_subdirectory(src/audio)
add_subdirectory(src/backbones)
add_subdirectory(src/nn)
add_subdirectory(src/flame)
if(ETHEAD_WITH_RENDER)
  add_subdirectory(src/render)
endif()
add_subdirectory(src/diffusion)
add_subdirectory(tools)
if(ETHEAD_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

if(ETHEAD_BUILD_TESTS)
  include(gtest)
  enable_testing()
  add_subdirectory(tests)
endif()

include(install)
