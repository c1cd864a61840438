add_test(NAME mase.masks_cli
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/masks_cli_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR}/configs/mase.json)
ethead_add_test(mase_modules_test SOURCES modules_test.cc DEPS ethead::mase)
ethead_add_test(mase_self_distillation_test SOURCES self_distillation_test.cc DEPS ethead::mase)
