# Sanitizer and fuzzing builds (docs/fuzzing.md).
#   -DETHEAD_SANITIZE=ON  AddressSanitizer + UndefinedBehaviorSanitizer on every
#                         target; any report ends the program (no recovery).
#   -DETHEAD_FUZZ=ON      also libFuzzer coverage instrumentation on every
#                         target and the harnesses under fuzz/ (clang only;
#                         implies ETHEAD_SANITIZE).
# Both are meant for a build folder of their own (scripts/fuzz.sh, scripts/sanitize_test.sh).
option(ETHEAD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(ETHEAD_FUZZ "Build the libFuzzer harnesses under fuzz/ (clang; implies ETHEAD_SANITIZE)" OFF)
if(ETHEAD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "ETHEAD_FUZZ needs clang (libFuzzer): configure with "
                        "-DCMAKE_CXX_COMPILER=clang++ (Debian: clang, libclang-rt-14-dev)")
  endif()
  set(ETHEAD_SANITIZE ON)
  # Coverage feedback for libFuzzer everywhere; the runtime (main, the driver)
  # is linked only into the harnesses (-fsanitize=fuzzer in fuzz/).
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
if(ETHEAD_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()
message(STATUS "ethead: sanitizers ${ETHEAD_SANITIZE}, fuzzers ${ETHEAD_FUZZ}")
