# ethead_add_component(<name> SOURCES ... PUBLIC_DEPS ... PRIVATE_DEPS ...)
# Declares the library target ethead_<name> (alias ethead::<name>) of one component.
function(ethead_add_component name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  set(target ethead_${name})
  add_library(${target} ${ARG_SOURCES})
  add_library(ethead::${name} ALIAS ${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(${target} PRIVATE -Wall -Wextra
                         $<$<BOOL:${ETHEAD_WARNINGS_AS_ERRORS}>:-Werror>)
  # Versioned SONAMEs: libethead_<name>.so.<major>.<minor> (before 1.0 the ABI
  # may change with every minor version, as the package's SameMinorVersion says).
  set_target_properties(${target} PROPERTIES OUTPUT_NAME ${target} EXPORT_NAME ${name}
                        VERSION ${PROJECT_VERSION}
                        SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
  set_property(GLOBAL APPEND PROPERTY ETHEAD_COMPONENTS ${target})
endfunction()

# ethead_add_test(<name> SOURCES ... DEPS ...): one GoogleTest executable,
# linked with the shared test helpers (ethead_test_util: tests/common/test_util.h).
function(ethead_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} ethead_test_util GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${name} PRIVATE
    ETHEAD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    ETHEAD_PYTHON="${ETHEAD_PYTHON}")
  # The sanitizer build runs the executables itself (scripts/sanitize_test.sh):
  # listing the tests at build time would start each one under ASan there.
  if(ETHEAD_SANITIZE)
    set(_discovery PRE_TEST)
  else()
    set(_discovery POST_BUILD)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 DISCOVERY_MODE ${_discovery}
                       PROPERTIES ENVIRONMENT "ETHEAD_LOG_LEVEL=warn")
endfunction()
