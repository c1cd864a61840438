# A program that links the installed library:
#   cmake --install build --prefix /opt/ethead
#   cmake -S docs/examples -B build-example -DCMAKE_PREFIX_PATH=/opt/ethead
#   cmake --build build-example && build-example/generate runs/tiny speech.wav out.npz
cmake_minimum_required(VERSION 3.18)
project(ethead_example CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(ethead REQUIRED)
add_executable(generate generate.cc)
target_link_libraries(generate PRIVATE ethead::pipeline)
