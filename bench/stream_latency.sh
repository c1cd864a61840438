#!/usr/bin/env bash
# Streaming latency: `ethead stream` fed a WAV file at the pace of its audio
# (--realtime, 20 ms chunks), once per sampler (DDIM 10, 25, 50 and DDPM over
# all 500 steps), each writing its per-window latencies as JSON; then the
# Markdown table of docs/streaming.md (bench/stream_table.py).
#   bench/stream_latency.sh <ethead> <run> <wav> <device> <output folder> [extra stream flags]
# e.g. on the GPU (scripts/gpu_figures.sh, stage "stream"):
#   bench/stream_latency.sh build-cuda/tools/ethead /tmp/ethead-gpu/run speech20s.wav cuda out/
# Environment: SAMPLERS (default "ddim:10 ddim:25 ddim:50 ddpm:0"), PYTHON (python3).
set -euo pipefail
E=$1; RUN=$2; WAV=$3; DEV=$4; OUT=$5
shift 5
PY=${PYTHON:-python3}
mkdir -p "$OUT"
for s in ${SAMPLERS:-ddim:10 ddim:25 ddim:50 ddpm:0}; do
  kind=${s%%:*}; steps=${s##*:}
  name=${kind}${steps/#0/500}
  "$E" stream --checkpoint "$RUN" --input "$WAV" --realtime --chunk-ms 20 --device "$DEV" \
      --sampler "$kind" --steps "$steps" --summary-only --report "$OUT/stream_$name.json" "$@" \
      > "$OUT/stream_$name.jsonl" 2> "$OUT/stream_$name.log" \
      || { tail "$OUT/stream_$name.log"; exit 1; }
  tail -n 1 "$OUT/stream_$name.log"
done
"$PY" "$(dirname "$0")/stream_table.py" "$OUT"/stream_*.json | tee "$OUT/stream_latency.md"
