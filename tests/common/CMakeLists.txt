# The helpers every test links (ethead_add_test): common/test_util.h.
add_library(ethead_test_util STATIC test_util.cc)
target_link_libraries(ethead_test_util PUBLIC GTest::gtest ethead::core)
target_include_directories(ethead_test_util PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(ethead_test_util PRIVATE
  ETHEAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ETHEAD_PYTHON="${ETHEAD_PYTHON}")
target_compile_options(ethead_test_util PRIVATE -Wall -Wextra
                       $<$<BOOL:${ETHEAD_WARNINGS_AS_ERRORS}>:-Werror>)
ethead_add_test(test_util_test SOURCES test_util_test.cc DEPS ethead::core)
