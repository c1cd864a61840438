add_test(NAME mase.masks_cli
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/masks_cli_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR}/configs/mase.json)
ethead_add_test(mase_modules_test SOURCES modules_test.cc DEPS ethead::mase)
ethead_add_test(mase_self_distillation_test SOURCES self_distillation_test.cc DEPS ethead::mase)
ethead_add_test(mase_speech_encoder_test SOURCES speech_encoder_test.cc DEPS ethead::mase)
# The speech encoder links alone: libethead_mase needs none of the trainer, the
# generators, the talking-head model, the data sets or the inference pipeline.
add_test(NAME mase.links_alone
         COMMAND sh -c "ldd $<TARGET_FILE:ethead_mase> | grep ethead_ && ! ldd $<TARGET_FILE:ethead_mase> | grep -E 'libethead_(train|diffusion|model|pipeline|data|backbones|flame)'")
