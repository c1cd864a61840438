ethead_add_test(backbones_test SOURCES backbones_test.cc DEPS ethead::backbones)
add_test(NAME backbones_convert_weights
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/convert_weights_test.py)
# Speed and full-size parity (run by hand; see docs/backbones.md).
add_executable(backbones_bench bench_backbones.cc)
target_link_libraries(backbones_bench PRIVATE ethead::backbones)
