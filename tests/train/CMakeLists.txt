ethead_add_test(train_test SOURCES optimizer_test.cc run_folder_test.cc trainer_test.cc distributed_unit_test.cc DEPS ethead::train ethead::io)
# The CLI end to end: kill -9 and --resume; two Gloo processes vs one.
add_test(NAME train.kill_resume
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR})
set_tests_properties(train.kill_resume PROPERTIES PASS_REGULAR_EXPRESSION "kill_resume_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
add_test(NAME train.distributed_gloo
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/distributed_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR})
set_tests_properties(train.distributed_gloo PROPERTIES
                     PASS_REGULAR_EXPRESSION "distributed_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
add_test(NAME train.run_lock
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/run_lock_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR})
set_tests_properties(train.run_lock PROPERTIES PASS_REGULAR_EXPRESSION "run_lock_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
if(TARGET ethead_video AND ETHEAD_WITH_ESPEAK AND ETHEAD_WITH_RENDER)
  # corpus videos -> prep av -> pretrain (kill -9, --resume), bit for bit.
  ethead_add_test(pretrain_test SOURCES pretrain_test.cc
                  DEPS ethead::train ethead::mase ethead::synth ethead::av ethead::flame ethead::io
                       ethead::audio ethead::render)
  add_dependencies(pretrain_test ethead)
  target_compile_definitions(pretrain_test PRIVATE ETHEAD_CLI="$<TARGET_FILE:ethead>")
endif()
# A run's TensorBoard event files (read back with a reader written from the format's
# specification) and its provenance (`ethead info --checkpoint`).
add_test(NAME train.run_records
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/run_records_test.py
                 $<TARGET_FILE:ethead> ${PROJECT_SOURCE_DIR})
set_tests_properties(train.run_records PROPERTIES PASS_REGULAR_EXPRESSION "run_records_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
