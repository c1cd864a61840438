ethead_add_test(backbones_test SOURCES backbones_test.cc DEPS ethead::backbones)
add_test(NAME backbones_convert_weights
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/convert_weights_test.py)
add_test(NAME backbones_embed_cli
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/embed_cli_test.py $<TARGET_FILE:ethead>)
