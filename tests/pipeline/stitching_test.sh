#!/bin/sh
# Window stitching as the model issue asks: no discontinuity at window borders
# beyond the data's own. The README demo's tiny model (its corpus, 600 CPU
# steps) generates the held-out speaker with DDIM 25; scripts/window_borders.py
# compares the mean jump into a window's first frame with the other jumps, for
# the prediction and for the ground truth at the same frames. With the default
# border blend the prediction's ratio must be within 10% of the data's; with
# --border-blend 0 (the paper's sampler) it is not, which shows the check
# can tell them apart.
# usage: stitching_test.sh <ethead> <source dir> <python>
set -eu
ethead=$1; src=$2; py=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$ethead" synth --output "$tmp/corpus" --speakers 8 --sentences 6 --seed 0 > "$tmp/synth.log" 2>&1
mkdir -p "$tmp/train" "$tmp/test"
for a in 01 02 03 04 05 06 07; do ln -s "$tmp/corpus/Actor_$a" "$tmp/train/Actor_$a"; done
ln -s "$tmp/corpus/Actor_08" "$tmp/test/Actor_08"
"$ethead" train --config "$src/configs/talking_head_tiny.json" --data "$tmp/train" \
    --output "$tmp/run" --quiet > "$tmp/train.log" 2>&1 || { tail "$tmp/train.log"; exit 1; }
for blend in 4 0; do
  "$ethead" infer --checkpoint "$tmp/run" --input "$tmp/test" --output "$tmp/pred$blend" \
      --sampler ddim --steps 25 --border-blend $blend --batch 60 --device cpu --quiet \
      > "$tmp/infer$blend.log" 2>&1 || { tail "$tmp/infer$blend.log"; exit 1; }
  "$py" "$src/scripts/window_borders.py" "$tmp/pred$blend" "$tmp/test" > "$tmp/borders$blend.json"
done
"$py" - "$tmp/borders4.json" "$tmp/borders0.json" <<'PY'
import json, sys
blend, plain = (json.load(open(f)) for f in sys.argv[1:3])
gt = blend["gt_border_to_inner_jump"]
print(f"border/inner jump: data {gt:.3f}, default blend {blend['pred_border_to_inner_jump']:.3f}, "
      f"no blend {plain['pred_border_to_inner_jump']:.3f} ({blend['borders']} borders)")
assert blend["pred_border_to_inner_jump"] <= 1.10 * gt, "window borders step beyond the data's own"
assert plain["pred_border_to_inner_jump"] > 1.10 * gt, "the check does not tell the samplers apart"
PY
echo "stitching_test: ok"
