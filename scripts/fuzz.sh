#!/usr/bin/env bash
# Builds (if needed) and runs one libFuzzer harness with ASan + UBSan for a
# given time, then prints what it did (docs/fuzzing.md):
#   scripts/fuzz.sh <target> <seconds> [libFuzzer flags...]
#   scripts/fuzz.sh --list
# Targets are the fuzz/fuzz_<target>.cc files. The seeds (fuzz/corpus/<target>,
# scripts/fuzz_seeds.py) are read; what the run adds goes to
# build-sanitize/fuzz/corpus/<target>, findings (crash-*, oom-*, timeout-*,
# leak-*) to build-sanitize/fuzz/findings/<target>/, the log to
# build-sanitize/fuzz/<target>.log. Exit status 0: no finding; 1: a finding
# (its input, the stack and the reproducer command are printed).
# FUZZ_NO_BUILD=1 skips the build step (scripts/sanitize_ci.sh builds first).
# FUZZ_FORK=1 runs libFuzzer's fork mode (-fork=1), which goes on after a
# finding and keeps every one (the long runs of docs/fuzzing.md); without it
# the first finding ends the run.
set -euo pipefail
cd "$(dirname "$0")/.."
targets=$(cd fuzz && ls fuzz_*.cc | grep -v fuzz_util | sed 's/^fuzz_//; s/\.cc$//')
if [ "${1:-}" = "--list" ]; then echo "$targets"; exit 0; fi
if [ $# -lt 2 ] || ! grep -qx "$1" <<<"$targets"; then
  echo "usage: scripts/fuzz.sh <target> <seconds> [libFuzzer flags]; targets:" $targets >&2
  exit 2
fi
target=$1 seconds=$2
shift 2
. scripts/sanitize_env.sh
if [ "${FUZZ_NO_BUILD:-0}" != 1 ]; then
  ethead_configure_sanitize
  nice ninja -C "$SANITIZE_DIR" "fuzz_$target" >"$SANITIZE_DIR/fuzz_$target.build.log" 2>&1 ||
    { tail -50 "$SANITIZE_DIR/fuzz_$target.build.log" >&2; exit 1; }
fi
work=$SANITIZE_DIR/fuzz
mkdir -p "$work/corpus/$target" "$work/findings/$target"
case $target in
  wav) dict=() ;;
  npy | npz | sequence | flame_model) dict=(-dict=fuzz/dict/npy.dict) ;;
  safetensors) dict=(-dict=fuzz/dict/safetensors.dict) ;;
  config) dict=(-dict=fuzz/dict/json.dict) ;;
  checkpoint)
    cat fuzz/dict/json.dict fuzz/dict/safetensors.dict >"$work/checkpoint.dict"  # names may repeat
    dict=(-dict="$work/checkpoint.dict") ;;
esac
log=$work/$target.log
# One FLAME model is 5023 vertices x 350 components (a 21 MB array) whatever
# the input: its inputs take seconds under ASan on a loaded machine.
timeout=20
[ "$target" != flame_model ] || timeout=120
# -rss_limit_mb: more than that is a finding (an OOM); -malloc_limit_mb is the
# same bound on one allocation. -timeout: one input running longer is one.
fork=()
if [ "${FUZZ_FORK:-0}" = 1 ]; then
  fork=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
fi
rc=0
started=$(date +%s)
nice -n 19 "$SANITIZE_DIR/fuzz/fuzz_$target" "$work/corpus/$target" "fuzz/corpus/$target" \
  -max_total_time="$seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=$timeout \
  -print_final_stats=1 -artifact_prefix="$work/findings/$target/" "${dict[@]}" "${fork[@]}" "$@" \
  >"$log" 2>&1 || rc=$?
elapsed_s=$(($(date +%s) - started))
stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -1; }
last() { { grep -o "$1" "$log" || true; } | tail -1 | sed 's/^[^ ]* //'; }
cov=$(last 'cov: [0-9]*')
ft=$(last 'ft: [0-9]*')
corpus=$(last 'corp: [0-9]*/[0-9a-zA-Z]*')
# slow-unit-* files are inputs over 10 s: reported, not findings (-timeout is).
execs=$(stat number_of_executed_units)
rate=$(stat average_exec_per_sec)
if [ -z "$execs" ]; then  # fork mode: "#<executions>: cov: ... time: <s>s job: ..."
  execs=$(last '^#[0-9]*' | tr -d '#')
  elapsed=$(last 'time: [0-9]*')
  rate=$(awk -v n="${execs:-0}" -v t="${elapsed:-0}" 'BEGIN { if (t > 0) printf "%d", n / t }')
fi
findings=$(find "$work/findings/$target" -type f ! -name 'slow-unit-*' | wc -l)
slow=$(find "$work/findings/$target" -type f -name 'slow-unit-*' | wc -l)
echo "fuzz $target: ${elapsed_s} s (bound ${seconds} s), ${execs:-?} executions, ${rate:-?} exec/s, coverage ${cov:-?} edges (${ft:-?} features)," \
  "corpus ${corpus:-?} (units/bytes), peak RSS $(stat peak_rss_mb) MB," \
  "findings ${findings} (exit ${rc}), slow units ${slow}"
if [ "$rc" -ne 0 ] || [ "$findings" -ne 0 ]; then
  grep -B2 -A40 -m1 -E 'ERROR: |FINDING|runtime error|==[0-9]+==' "$log" >&2 || tail -60 "$log" >&2
  ls "$work/findings/$target" >&2
  echo "reproduce: $SANITIZE_DIR/fuzz/fuzz_$target $work/findings/$target/<file>" >&2
  exit 1
fi
