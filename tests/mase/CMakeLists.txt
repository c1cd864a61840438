add_test(NAME mase.masks_cli
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/masks_cli_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR}/configs/mase.json)
