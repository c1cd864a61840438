#!/usr/bin/env bash
# The GPU figures of docs/performance.md and docs/talking-head.md, on one CUDA
# host (docs/gpu.md has the build recipe):
#   scripts/gpu_figures.sh <corpus folder | corpus .tar.xz | -> <output folder> [stage ...]
# Stages (default: all but mase and ethead, in this order; "-" for the corpus where no
# stage needs one: mase, ethead, and stream after ethead):
#   build   scripts/gpu_build.sh (LibTorch from the host's PyTorch)
#   tests   the CUDA tests: graphs = eager loop, CPU = CUDA, C++ = eager PyTorch on the GPU
#   train   configs/talking_head.json (the paper's generators; mel + prosody features in
#           place of WavLM / emotion2vec, whose weights are not on the host) at batch 64 on
#           actors 1-7 of an `ethead synth` corpus, validated on actor 8
#   bench   `ethead bench` (CUDA graphs, bf16, eager) and bench/eager_reference.py
#   eval    the trained model on actor 8: DDPM 500 steps against DDIM 50 (fp32 and bf16),
#           and both with the border blend of 4 frames; window_borders.py --onset on each
#   mase    bench/mase_bench on configs/mase.json (the paper's MASE) at batch 64, bf16 and
#           fp32: clips/s, peak memory, MFU (docs/mase-training.md); a profile of two bf16
#           steps, summarised by bench/trace_summary.py into mase_profile.md
#   ethead  bench/train_bench on configs/ethead.json ("Ours full": WavLM and emotion2vec
#           fine-tuned, MASE enhancement, L_emo) at batch 64, bf16; random backbone, MASE and
#           latent weights (speed does not depend on them). Its run (one checkpoint) is the
#           paper-configuration model that a later stream stage times (docs/ethead.md)
#   stream  `ethead stream` latency per window (bench/stream_latency.sh) on the ethead stage's
#           run if it ran, else the train stage's: 20 s of speech (actor 8's, or the ethead
#           stage's clips without a corpus) fed at the pace of its audio, DDIM 10/25/50 and
#           DDPM 500, fp32 and bf16 (docs/streaming.md)
# Environment: TRAIN_STEPS (3000), TRAIN_SECONDS (stop training then and go on from the
# last checkpoint; default no limit), VAL_EVERY (500, also the checkpoint cadence),
# WARMUP (500), BENCH_DDPM_STEPS (time that many DDPM steps and scale to 500; default all),
# STREAM_PRECISIONS ("fp32 bf16"), PYTHON (python3).
set -euo pipefail
cd "$(dirname "$0")/.."
CORPUS=$1
OUTD=$2
shift 2
STAGES=" ${*:-build tests train bench eval stream} "
PY=${PYTHON:-python3}
B=${BUILD_DIR:-build-cuda}
E=$B/tools/ethead
WORK=${WORK_DIR:-/tmp/ethead-gpu}
mkdir -p "$OUTD" "$WORK"
OUTD=$(realpath "$OUTD")
has() { [[ "$STAGES" == *" $1 "* ]]; }
say() { echo "[$(date +%T)] $*"; }

if has build; then
  say "build"
  TARGETS=${TARGETS-ethead pipeline_test pipeline_stream_test train_test mase_bench train_bench} scripts/gpu_build.sh > "$OUTD/build.log" 2>&1 || { tail -40 "$OUTD/build.log"; exit 1; }
  "$E" info > "$OUTD/info.txt"
  grep -E "NCCL|error" "$OUTD/build.log" | head -5 || true
fi

if [ -f "$CORPUS" ]; then
  rm -rf "$WORK/corpus"
  tar xJf "$CORPUS" -C "$WORK"
  CORPUS=$WORK/corpus
fi
SPLIT=$WORK/split
if [ "$CORPUS" != - ]; then
  rm -rf "$SPLIT"
  mkdir -p "$SPLIT/train" "$SPLIT/test"
  for a in 01 02 03 04 05 06 07; do ln -s "$(realpath "$CORPUS/Actor_$a")" "$SPLIT/train/Actor_$a"; done
  ln -s "$(realpath "$CORPUS/Actor_08")" "$SPLIT/test/Actor_08"
fi
FEATURES=(--set model.features.content=mel --set model.features.emotion=prosody
          --set model.flame.model=synthetic --set model.flame.regions=synthetic
          --set train.backbones=frozen)

if has tests; then
  say "tests"
  "$B/tests/pipeline/pipeline_test" --gtest_filter='*Cuda*:*Eager*:*Agree*' \
      > "$OUTD/cuda_tests.log" 2>&1 || { tail -60 "$OUTD/cuda_tests.log"; exit 1; }
  grep -E "OK|FAILED|max diff|worst|cpu vs cuda" "$OUTD/cuda_tests.log" || true
  "$B/tests/pipeline/pipeline_stream_test" --gtest_filter='*Cuda*' \
      > "$OUTD/cuda_stream_tests.log" 2>&1 || { tail -60 "$OUTD/cuda_stream_tests.log"; exit 1; }
  grep -E "OK|FAILED|max diff" "$OUTD/cuda_stream_tests.log" || true
  "$B/tests/train/train_test" --gtest_filter='Distributed*' > "$OUTD/distributed_tests.log" 2>&1 \
      || { tail -60 "$OUTD/distributed_tests.log"; exit 1; }
  grep -E "OK|FAILED|SKIPPED" "$OUTD/distributed_tests.log" || true
  "$PY" tests/train/distributed_test.py "$E" . --device cuda --ranks 1 2>&1 | tail -3
fi

RUN=${RUN_DIR:-$WORK/run}  # paper-size checkpoints are ~1 GB each: kept out of OUTD
if has train; then
  say "train"
  rm -rf "$RUN"
  STEPS=${TRAIN_STEPS:-3000}
  VAL=${VAL_EVERY:-500}
  rc=0
  timeout "${TRAIN_SECONDS:-0}" "$E" train --config configs/talking_head.json "${FEATURES[@]}" \
      --set train.steps="$STEPS" --set train.validate_every="$VAL" \
      --set train.checkpoint_every="$VAL" --set train.optimizer.warmup_steps="${WARMUP:-500}" \
      --set train.val_clips=60 --set train.val_batch=60 --set train.device=cuda \
      --data "$SPLIT/train" --val "$SPLIT/test" --output "$RUN" > "$OUTD/train.log" 2>&1 || rc=$?
  [ "$rc" = 0 ] || [ "$rc" = 124 ] || { tail -40 "$OUTD/train.log"; exit 1; }
  [ "$rc" = 124 ] && say "training stopped after ${TRAIN_SECONDS} s; going on from its last checkpoint"
  cp "$RUN/log.jsonl" "$RUN/val_metrics.md" "$OUTD/"
  grep '"type":"train"' "$RUN/log.jsonl" | tail -n 2
  grep '"type":"val"' "$RUN/log.jsonl" | tail -n 1
fi

if has bench; then
  say "bench"
  for v in "graphs 256" "graphs_bf16 256 --bf16" "eager 64 --no-cuda-graphs"; do
    read -r name utts flags <<< "$v"
    # shellcheck disable=SC2086
    "$E" bench --checkpoint "$RUN" --device cuda --seconds 10 --utterances "$utts" $flags \
        ${BENCH_DDPM_STEPS:+--ddpm-steps "$BENCH_DDPM_STEPS"} \
        > "$OUTD/bench_$name.json" 2> "$OUTD/bench_$name.log" || { tail "$OUTD/bench_$name.log"; exit 1; }
    echo "$name: $(tr -d '\n ' < "$OUTD/bench_$name.json")"
  done
  CK=$(ls -d "$RUN"/checkpoints/step_* | tail -n 1)
  "$PY" bench/eager_reference.py bench "$CK" --device cuda --seconds 10 --ddpm-steps 100 \
      > "$OUTD/bench_pytorch_eager.json"
  echo "pytorch eager: $(tr -d '\n ' < "$OUTD/bench_pytorch_eager.json")"
fi
if has eval; then
  say "eval"
  FLAME=$WORK/flame
  "$E" flame-synth --output "$FLAME" --seed 0 > /dev/null
  for v in "ddpm 0 fp32 0" "ddim 50 fp32 0" "ddim 50 bf16 0" "ddpm 0 fp32 4" "ddim 50 fp32 4"; do
    read -r sampler steps prec blend <<< "$v"
    name=${sampler}${steps}_$prec
    flag=(--border-blend "$blend")
    [ "$blend" != 0 ] && name=${name}_blend$blend
    [ "$prec" = bf16 ] && flag+=(--bf16)
    t0=$(date +%s%N)
    "$E" infer --checkpoint "$RUN" --input "$SPLIT/test" --output "$WORK/pred_$name" \
        --sampler "$sampler" --steps "$steps" --batch 64 --device cuda "${flag[@]}" --quiet \
        > "$OUTD/infer_$name.log" 2>&1
    echo "$(( ($(date +%s%N) - t0) / 1000000 ))" > "$OUTD/infer_$name.ms"
    "$E" eval --flame "$FLAME/model.npz" --regions "$FLAME/regions.npz" \
        --gt "$SPLIT/test/Actor_08" --pred "$WORK/pred_$name/Actor_08" \
        --output "$OUTD/metrics_$name.json" --markdown "$OUTD/metrics_$name.md" > /dev/null
    echo "$name: $(cat "$OUTD/infer_$name.ms") ms"
    cat "$OUTD/metrics_$name.md"
    "$PY" scripts/window_borders.py "$WORK/pred_$name" "$SPLIT/test" --onset | tee "$OUTD/borders_$name.json"
  done
fi

if has mase; then
  say "mase"
  for prec in bf16 fp32; do
    prof=()
    [ "$prec" = bf16 ] && prof=(--profile "$WORK/mase_trace.json")
    "$B/bench/mase_bench" --config configs/mase.json --batch 64 --device cuda --precision "$prec" \
        "${prof[@]}" > "$OUTD/mase_bench_$prec.jsonl" 2> "$OUTD/mase_bench_$prec.log" \
        || { tail "$OUTD/mase_bench_$prec.log"; exit 1; }
    cat "$OUTD/mase_bench_$prec.jsonl"
  done
  "$PY" bench/trace_summary.py "$WORK/mase_trace.json" --top 25 > "$OUTD/mase_profile.md"
  head -16 "$OUTD/mase_profile.md"
fi

if has ethead; then
  say "ethead"
  rm -rf "$WORK/ethead-bench"
  "$B/bench/train_bench" --config configs/ethead.json --device cuda --steps "${BENCH_STEPS:-20}" \
      --clips 64 --work "$WORK/ethead-bench" --set model.flame.model=synthetic \
      --set model.flame.regions=synthetic > "$OUTD/train_bench_ethead.json" \
      2> "$OUTD/train_bench_ethead.log" || { tail "$OUTD/train_bench_ethead.log"; exit 1; }
  grep -E '"(steps_per_s|peak_gpu_mib|wall_s)"' "$OUTD/train_bench_ethead.json"
  RUN=$WORK/ethead-bench/run
fi

if has stream; then
  say "stream"
  WAV=$WORK/stream_speech.wav
  SPEECH=$SPLIT/test/Actor_08
  [ -d "$SPEECH" ] || SPEECH=$WORK/ethead-bench/data/Actor_1
  # 20 s of clips end to end, one 16 kHz WAV.
  "$PY" - "$SPEECH" "$WAV" <<'PY'
import glob, sys, wave
import numpy as np
parts, rate = [], None
for p in sorted(glob.glob(sys.argv[1] + "/*.wav")):
    with wave.open(p) as w:
        rate = rate or w.getframerate()
        assert w.getframerate() == rate and w.getnchannels() == 1 and w.getsampwidth() == 2, p
        parts.append(np.frombuffer(w.readframes(w.getnframes()), dtype="<i2"))
    if sum(map(len, parts)) >= 20 * rate:
        break
x = np.concatenate(parts)[: 20 * rate]
with wave.open(sys.argv[2], "wb") as w:
    w.setnchannels(1); w.setsampwidth(2); w.setframerate(rate); w.writeframes(x.tobytes())
PY
  for prec in ${STREAM_PRECISIONS:-fp32 bf16}; do
    flag=()
    [ "$prec" = bf16 ] && flag=(--bf16)
    PYTHON="$PY" bench/stream_latency.sh "$E" "$RUN" "$WAV" cuda "$OUTD/stream_$prec" "${flag[@]}"
  done
fi

say "done"
