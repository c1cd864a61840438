# The CLI as a user meets it: exit codes and messages.
set(_ethead $<TARGET_FILE:ethead>)
add_test(NAME cli.version COMMAND ${_ethead} --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^ethead ${PROJECT_VERSION}")
add_test(NAME cli.info COMMAND ${_ethead} info)
set_tests_properties(cli.info PROPERTIES PASS_REGULAR_EXPRESSION "libtorch +[0-9]+\\.[0-9]+.*blas .*threads +[0-9]+")
add_test(NAME cli.info_json COMMAND ${_ethead} info --json)
set_tests_properties(cli.info_json PROPERTIES PASS_REGULAR_EXPRESSION "\"torch_version\"")
add_test(NAME cli.info_help COMMAND ${_ethead} info --help)
set_tests_properties(cli.info_help PROPERTIES PASS_REGULAR_EXPRESSION "usage: ethead info")
add_test(NAME cli.unknown_command COMMAND ${_ethead} frobnicate)
set_tests_properties(cli.unknown_command PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.unknown_option COMMAND ${_ethead} info --bogus)
set_tests_properties(cli.unknown_option PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.unknown_option_message COMMAND sh -c "${_ethead} info --bogus 2>&1; test $? -eq 1")
set_tests_properties(cli.unknown_option_message PROPERTIES
  PASS_REGULAR_EXPRESSION "ethead info: error: ethead info: unknown option --bogus")
add_test(NAME cli.bad_log_level COMMAND sh -c "ETHEAD_LOG_LEVEL=loud ${_ethead} info 2>&1; test $? -eq 1")
set_tests_properties(cli.bad_log_level PROPERTIES PASS_REGULAR_EXPRESSION "unknown log level 'loud'")
# ethead eval end to end on the synthetic FLAME model (tests/cli/eval_test.sh).
add_test(NAME cli.eval COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/eval_test.sh ${_ethead} ${ETHEAD_PYTHON})
set_tests_properties(cli.eval PROPERTIES PASS_REGULAR_EXPRESSION "eval_cli_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
# ethead synth: determinism across processes and thread counts (tests/cli/synth_test.sh).
if(ETHEAD_WITH_ESPEAK)
  add_test(NAME cli.synth COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/synth_test.sh ${_ethead} ${ETHEAD_PYTHON})
  set_tests_properties(cli.synth PROPERTIES PASS_REGULAR_EXPRESSION "synth_cli_test: ok"
                       ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
endif()
# ethead prep 3d: the cache's contents against torchaudio and the clips' pitch, and train --cache
# against the same run computing the features on load (tests/cli/prep_test.py).
add_test(NAME cli.prep_3d
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/prep_test.py ${_ethead}
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.prep_3d PROPERTIES PASS_REGULAR_EXPRESSION "prep_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
# ethead bench: the JSON of a quick CPU run (tests/cli/bench_test.py).
add_test(NAME cli.bench
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/bench_test.py ${_ethead}
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.bench PROPERTIES PASS_REGULAR_EXPRESSION "bench_test: ok"
                     ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
# The bad-input suite: every command given bad files, folders, options, a full disk and a
# read-only folder; exit codes, messages, and that nothing was created, deleted or left
# half-written (tests/cli/bad_inputs.py, docs/reliability.md).
add_test(NAME cli.bad_inputs
         COMMAND ${ETHEAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/bad_inputs.py ${_ethead}
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(cli.bad_inputs PROPERTIES PASS_REGULAR_EXPRESSION "bad_inputs: ok"
                     TIMEOUT 400)
