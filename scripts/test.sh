#!/usr/bin/env bash
# Builds ethead and runs the whole test suite (CI runs exactly this), then the
# sanitizer and fuzzing stage. The build must print no compiler warning: a
# fresh build in CI shows every one.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/check_format.sh
log=$(mktemp)
trap 'rm -f "$log"' EXIT
scripts/build.sh "$@" 2>&1 | tee "$log"
if grep -q "warning:" "$log"; then
  echo "test.sh: the build printed compiler warnings:" >&2
  grep "warning:" "$log" | sort | uniq -c >&2
  exit 1
fi
ctest --test-dir "${BUILD_DIR:-build}" --output-on-failure --parallel "$(nproc)" --timeout 900
# The sanitizer and fuzzing stage (docs/fuzzing.md): a clang ASan + UBSan
# build of the unit tests of core, io, audio, flame and metrics, and 60 s of
# each fuzz target. SANITIZE=0 skips it in a local run; CI never does.
if [ "${SANITIZE:-1}" != 0 ]; then
  scripts/sanitize_ci.sh
fi
