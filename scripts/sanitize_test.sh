#!/usr/bin/env bash
# Builds the unit tests of core, io, audio, flame and metrics with ASan + UBSan
# (clang, build-sanitize/, the same folder as the fuzzers) and runs them; any
# sanitizer report fails the test (docs/fuzzing.md lists the suites that stay
# out and why).
#   scripts/sanitize_test.sh [gtest-executable...]   default: all of SANITIZE_TESTS
set -euo pipefail
cd "$(dirname "$0")/.."
SANITIZE_TESTS=(test_util_test core_test io_test audio_decode_test audio_mel_test audio_f0_test
                audio_f0_praat_test audio_saliency_test flame_rotations_test flame_model_test
                metrics_test)
tests=("$@")
[ ${#tests[@]} -gt 0 ] || tests=("${SANITIZE_TESTS[@]}")
. scripts/sanitize_env.sh
ethead_configure_sanitize
if [ "${SANITIZE_NO_BUILD:-0}" != 1 ]; then
  nice ninja -C "$SANITIZE_DIR" "${tests[@]}" >"$SANITIZE_DIR/tests.build.log" 2>&1 ||
    { grep -B5 -A30 -m1 -E "error|FAILED" "$SANITIZE_DIR/tests.build.log" >&2; exit 1; }
fi
mkdir -p "$SANITIZE_DIR/test-logs"
export ETHEAD_LOG_LEVEL=warn  # as ethead_add_test's ctest entries set it
# Two at a time (the machine's two cores); each test's log is kept.
run_one() {
  local t=$1 start end rc=0
  start=$(date +%s)
  (cd "$SANITIZE_DIR" && exec "$(find . -name "$t" -type f -perm -u+x | head -1)" --gtest_brief=1) \
    >"$SANITIZE_DIR/test-logs/$t.log" 2>&1 || rc=$?
  end=$(date +%s)
  if [ $rc -eq 0 ]; then
    echo "sanitize: $t passed ($((end - start)) s)"
  else
    echo "sanitize: $t FAILED (exit $rc, $((end - start)) s); its log:"
    grep -E -A40 -m1 "ERROR: |runtime error|\[  FAILED  \]" "$SANITIZE_DIR/test-logs/$t.log" ||
      tail -40 "$SANITIZE_DIR/test-logs/$t.log"
  fi
  return $rc
}
export -f run_one
export SANITIZE_DIR
printf '%s\n' "${tests[@]}" | xargs -P 2 -I{} bash -c 'run_one {}'
