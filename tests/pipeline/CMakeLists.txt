ethead_add_test(pipeline_test SOURCES talking_head_test.cc finetune_test.cc
                DEPS ethead::pipeline ethead::train ethead::backbones)
ethead_add_test(pipeline_stream_test SOURCES streaming_test.cc
                DEPS ethead::pipeline ethead::train ethead::backbones)
# The installed library and its CMake package: docs/examples built against it and run.
add_test(NAME pipeline.install_example
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR} ${ETHEAD_PYTHON})
set_tests_properties(pipeline.install_example PROPERTIES
                     PASS_REGULAR_EXPRESSION "install_test: ok" ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
add_test(NAME pipeline.infer_cli
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/infer_cli_test.sh $<TARGET_FILE:ethead>
                 ${PROJECT_SOURCE_DIR} ${ETHEAD_PYTHON})
set_tests_properties(pipeline.infer_cli PROPERTIES
                     PASS_REGULAR_EXPRESSION "infer_cli_test: ok" ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
# Window stitching of a trained tiny model against the data's own (a few minutes on 2 cores).
add_test(NAME pipeline.window_stitching
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/stitching_test.sh $<TARGET_FILE:ethead>
                 ${PROJECT_SOURCE_DIR} ${ETHEAD_PYTHON})
# COST: started first, alongside the others, not alone at the end of a fresh run.
set_tests_properties(pipeline.window_stitching PROPERTIES COST 1000
                     PASS_REGULAR_EXPRESSION "stitching_test: ok" ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
# scripts/window_borders.py on sequences with known border steps.
add_test(NAME pipeline.window_borders_tool
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/window_borders_test.py
                 ${PROJECT_SOURCE_DIR}/scripts/window_borders.py)
set_tests_properties(pipeline.window_borders_tool PROPERTIES PASS_REGULAR_EXPRESSION
                     "window_borders_test: ok")
# ethead stream on standard input and output: formats, chunk sizes, equality with infer, bad input.
add_test(NAME pipeline.stream_cli
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/stream_cli_test.sh $<TARGET_FILE:ethead>
                 ${PROJECT_SOURCE_DIR} ${ETHEAD_PYTHON})
set_tests_properties(pipeline.stream_cli PROPERTIES
                     PASS_REGULAR_EXPRESSION "stream_cli_test: ok" ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
# scripts/lead_in.py: silence before the clips, and off the generated sequences again.
add_test(NAME pipeline.lead_in_tool
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/lead_in_test.py
                 ${PROJECT_SOURCE_DIR}/scripts/lead_in.py)
set_tests_properties(pipeline.lead_in_tool PROPERTIES PASS_REGULAR_EXPRESSION "lead_in_test: ok")
