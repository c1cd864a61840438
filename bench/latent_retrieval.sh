#!/usr/bin/env bash
# The latent-space figure of docs/latent.md: speech -> motion retrieval top-1 / top-5
# among 64 held-out windows, for the audio-visual MASE, the audio-only variant and an
# untrained-MASE baseline (one pre-training step), each tiny, then `ethead train-latent`
# tiny on the 3D synthetic corpus with held-out speakers.
#
#   usage: bench/latent_retrieval.sh <ethead binary> <work folder> [--set for train-latent ...]
#
# Corpus: MASE pre-trains on the videos of speaker 01 (`ethead synth --speakers 1 --video`);
# the latent space trains on speakers 01-04 of `ethead synth --speakers 6` and is scored on
# speakers 05-06, whom neither MASE nor the motion encoders have heard. Prints one JSON line
# per variant (the last validation record) and writes <work>/latent_retrieval.json.
set -euo pipefail
E=$(realpath "$1")
W=$2
shift 2
SRC=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$W"
cd "$W"
t0=$(date +%s)
[ -d av-corpus ] || "$E" synth --output av-corpus --speakers 1 --sentences 2 --video \
    --video-size 64 --quiet
[ -d av-cache ] || "$E" prep av --input av-corpus/videos --output av-cache --face-size 32 --quiet
[ -d synth3d ] || "$E" synth --output synth3d --speakers 6 --sentences 6 --quiet
mkdir -p split/train split/val
for a in 01 02 03 04; do ln -sfn "$(pwd)/synth3d/Actor_$a" split/train/Actor_$a; done
for a in 05 06; do ln -sfn "$(pwd)/synth3d/Actor_$a" split/val/Actor_$a; done
echo "data ready after $(( $(date +%s) - t0 )) s" >&2

declare -A MASE_SETS=(
  [av]=""
  [audio_only]="--set model.visual_branch=false"
  [untrained]="--set train.steps=1"
)
out=latent_retrieval.json
echo "{" > "$out.tmp"
first=1
for v in av audio_only untrained; do
  # shellcheck disable=SC2086
  [ -d "enc-$v" ] || {
    "$E" pretrain --config "$SRC/configs/mase_tiny.json" --data av-cache --output "mase-$v" \
        --set train.device=cpu ${MASE_SETS[$v]} --quiet
    "$E" export-encoder --run "mase-$v" --output "enc-$v" --quiet
  }
  s=$(date +%s)
  # A finished run is read again, not retrained.
  [ -f "latent-$v/log.jsonl" ] && grep -q '"type":"val"' "latent-$v/log.jsonl" ||
    "$E" train-latent --config "$SRC/configs/latent_tiny.json" --encoder "enc-$v" \
        --data split/train --val split/val --output "latent-$v" --set train.device=cpu "$@" \
        --quiet > /dev/null
  val=$(grep '"type":"val"' "latent-$v/log.jsonl" | tail -n 1)
  echo "$v (train-latent $(( $(date +%s) - s )) s): $val"
  [ $first = 1 ] || echo "," >> "$out.tmp"
  first=0
  printf '"%s": %s' "$v" "$val" >> "$out.tmp"
done
echo "}" >> "$out.tmp"
mv "$out.tmp" "$out"
echo "wrote $W/$out after $(( $(date +%s) - t0 )) s" >&2
