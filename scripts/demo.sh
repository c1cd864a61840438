#!/usr/bin/env bash
# The README's main job on the embedded default: installs what is needed,
# builds the CLI, generates a small synthetic corpus (8 speakers x 60 clips),
# trains the tiny configuration on the CPU, generates the held-out speaker's
# clips (and any WAV files named on the command line), scores them with the
# paper's metrics, renders a preview video and draws two plots.
#   scripts/demo.sh [my_speech.wav ...]        outputs under demo/ (DEMO_DIR)
# DEMO_STEPS sets the training steps (default: the tiny configuration's 600);
# DEMO_SAMPLER is ddim (25 steps, the default) or ddpm (all 500 steps, the
# paper's sampler). DEMO_STEPS=3600 DEMO_SAMPLER=ddpm moves the face and the
# head about as smoothly as the data (docs/ethead.md, "Smoothness").
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${DEMO_DIR:-demo}
case "${DEMO_SAMPLER:-ddim}" in
  ddim) SAMPLER=(--sampler ddim --steps 25) ;;
  ddpm) SAMPLER=(--sampler ddpm --steps 0) ;;
  *) echo "demo.sh: DEMO_SAMPLER must be ddim or ddpm, got '$DEMO_SAMPLER'" >&2; exit 2 ;;
esac
TRAIN_SET=()
if [ -n "${DEMO_STEPS:-}" ]; then
  [[ "$DEMO_STEPS" =~ ^[1-9][0-9]*$ ]] || { echo "demo.sh: DEMO_STEPS must be a positive integer, got '$DEMO_STEPS'" >&2; exit 2; }
  TRAIN_SET=(--set train.steps="$DEMO_STEPS")
fi
WAVS=()
for w in "$@"; do WAVS+=("$(realpath "$w")"); done

scripts/setup.sh
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$BUILD_DIR" --parallel "$(nproc)" --target ethead
E="$BUILD_DIR/tools/ethead"
start=$(date +%s)

echo "== 1/6 synthetic corpus"
"$E" synth --output "$OUT/corpus" --speakers 8 --sentences 6 --seed 0
rm -rf "$OUT/split"
mkdir -p "$OUT/split/train" "$OUT/split/test"
for a in 01 02 03 04 05 06 07; do ln -s "$(realpath "$OUT/corpus/Actor_$a")" "$OUT/split/train/Actor_$a"; done
ln -s "$(realpath "$OUT/corpus/Actor_08")" "$OUT/split/test/Actor_08"  # held-out speaker

echo "== 2/6 training (configs/talking_head_tiny.json, CPU)"
rm -rf "$OUT/run"
"$E" train --config configs/talking_head_tiny.json --data "$OUT/split/train" \
    --val "$OUT/split/test" --output "$OUT/run" "${TRAIN_SET[@]}"

echo "== 3/6 inference on the held-out speaker"
rm -rf "$OUT/pred"
"$E" infer --checkpoint "$OUT/run" --input "$OUT/split/test" --output "$OUT/pred" \
    "${SAMPLER[@]}" --device cpu
if [ ${#WAVS[@]} -gt 0 ]; then
  mkdir -p "$OUT/yours"
  for w in "${WAVS[@]}"; do
    "$E" infer --checkpoint "$OUT/run" --input "$w" --output "$OUT/yours" "${SAMPLER[@]}" \
        --device cpu --render
  done
fi

echo "== 4/6 metrics"
"$E" eval --flame "$OUT/corpus/flame/model.npz" --regions "$OUT/corpus/flame/regions.npz" \
    --gt "$OUT/split/test/Actor_08" --pred "$OUT/pred/Actor_08" --output "$OUT/metrics.json" \
    --markdown "$OUT/metrics.md" --per-emotion

echo "== 5/6 preview video"
clip=$(cd "$OUT/pred" && find . -name '*.npz' | sort | head -n 1)
clip=${clip#./}
"$E" render --flame "$OUT/corpus/flame/model.npz" --input "$OUT/pred/$clip" \
    --audio "$OUT/split/test/${clip%.npz}.wav" --output "$OUT/preview.mp4" --view both

echo "== 6/6 plots"
/usr/bin/python3 scripts/demo_plots.py "$OUT/run" "$OUT/split/test/$clip" "$OUT/pred/$clip" \
    "$OUT/plots" > /dev/null

echo
echo "done in $(( $(date +%s) - start )) s (after the build):"
echo "  corpus             $OUT/corpus (docs/synthetic-corpus.md)"
echo "  trained model      $OUT/run (log.jsonl, checkpoints/)"
echo "  generated FLAME    $OUT/pred/**/*.npz"
[ ${#WAVS[@]} -gt 0 ] && echo "  your WAV files     $OUT/yours (.npz and .mp4)"
echo "  metrics            $OUT/metrics.md"
cat "$OUT/metrics.md"
echo "  preview video      $OUT/preview.mp4"
echo "  plots              $OUT/plots/head_pose.png, $OUT/plots/loss.png"
