#!/usr/bin/env bash
# The sanitizer and fuzzing stage of CI (scripts/test.sh runs it after ctest):
# builds build-sanitize/ (clang, ASan + UBSan + libFuzzer coverage), runs the
# unit tests of core, io, audio, flame and metrics under the sanitizers, then
# every fuzz target for a fixed number of inputs from a fixed seed (about
# FUZZ_SECONDS, default 60, each), FUZZ_JOBS (default 4) at a time. Each kept crash input in fuzz/corpus/ is re-run first, as a
# regression test. Prints the minutes each part took.
set -euo pipefail
cd "$(dirname "$0")/.."
FUZZ_SECONDS=${FUZZ_SECONDS:-60}
FUZZ_JOBS=${FUZZ_JOBS:-4}  # fuzz targets at a time: 8 targets in two rounds (docs/fuzzing.md)
. scripts/sanitize_env.sh
t0=$(date +%s)
ethead_configure_sanitize
targets=$(scripts/fuzz.sh --list)
tests=(test_util_test core_test io_test audio_decode_test audio_mel_test audio_f0_test
       audio_f0_praat_test audio_saliency_test flame_rotations_test flame_model_test metrics_test)
# shellcheck disable=SC2046
nice ninja -C "$SANITIZE_DIR" "${tests[@]}" $(printf 'fuzz_%s ' $targets) \
  >"$SANITIZE_DIR/ci.build.log" 2>&1 ||
  { grep -B5 -A30 -m1 -E "error|FAILED" "$SANITIZE_DIR/ci.build.log" >&2; exit 1; }
t1=$(date +%s)
SANITIZE_NO_BUILD=1 scripts/sanitize_test.sh "${tests[@]}"
t2=$(date +%s)
# CI's fuzzing is deterministic: a fixed seed (FUZZ_SEED) and a fixed number
# of inputs per target (FUZZ_RUNS_SCALE x the table below, about FUZZ_SECONDS
# at the rates of a clean-clone run on 2 cores, four targets at a time), with
# FUZZ_SECONDS x 2 as the bound should a machine be slower. The same commit
# then meets the same inputs on every run: a finding fails CI on the commit
# that makes it reachable, not on a later one by chance. Exploration belongs
# to the long runs (docs/fuzzing.md).
FUZZ_SEED=${FUZZ_SEED:-1}
FUZZ_RUNS_SCALE=${FUZZ_RUNS_SCALE:-1}
runs_of() {
  case $1 in
    npy) echo 600000 ;;  # ~20,000 exec/s
    flame_model) echo 1000 ;;  # one input is a 21 MB model
    wav) echo 20000 ;;
    av_cache) echo 8000 ;;  # a folder of two files written per input
    *) echo 25000 ;;  # checkpoint, config, npz, safetensors, sequence, ... ~500-1,100 exec/s
  esac
}
fuzz_one() {
  FUZZ_NO_BUILD=1 scripts/fuzz.sh "$1" $((FUZZ_SECONDS * 2)) -seed="$FUZZ_SEED" \
    -runs=$(($(runs_of "$1") * FUZZ_RUNS_SCALE))
}
export -f runs_of fuzz_one
export FUZZ_SECONDS FUZZ_SEED FUZZ_RUNS_SCALE
# shellcheck disable=SC2086
printf '%s\n' $targets | xargs -P "$FUZZ_JOBS" -I{} bash -c 'fuzz_one "$1"' _ {}
t3=$(date +%s)
minutes() { awk -v s="$1" 'BEGIN { printf "%.1f", s / 60 }'; }
echo "sanitize_ci: build $(minutes $((t1 - t0))) min, sanitizer tests $(minutes $((t2 - t1))) min," \
  "fuzzing $(minutes $((t3 - t2))) min, total $(minutes $((t3 - t0))) min"
