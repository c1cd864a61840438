#!/usr/bin/env bash
# MASE's probe end to end on the synthetic corpus (docs/mase-training.md, "The probe"):
#   scripts/mase_probe.sh <work folder> [pretraining steps, default 300]
# 1. `ethead synth --video`: 4 speakers (240 clips), videos at 64 px;
# 2. `ethead prep av` on the videos of speakers 1-3 (speaker 4 is held out of
#    pre-training and of the probe's training);
# 3. per seed 0, 1, 2: `ethead pretrain` of configs/mase_tiny.json, audio-visual
#    and audio-only (model.visual_branch=false), then `ethead export-encoder`;
# 4. bench/mase_probe: the two-layer MLP on the frozen pooled features of every
#    clip, trained on speakers 1-3, scored on speaker 4, for the two encoders and
#    a randomly initialised one: <work>/probe.json, the table on stdout.
# Finished steps are reused (a rerun resumes). ETHEAD / PROBE name the binaries
# (default build/tools/ethead, build/bench/mase_probe); EXTRA_SETS adds
# `--set` assignments to every pre-training (e.g. "train.device=cuda").
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { echo "usage: scripts/mase_probe.sh <work folder> [steps]" >&2; exit 2; }
work=$1 steps=${2:-300}
ethead=${ETHEAD:-build/tools/ethead} probe=${PROBE:-build/bench/mase_probe}
heldout=4
mkdir -p "$work"
if [ ! -f "$work/corpus/manifest.json" ]; then
  "$ethead" synth --output "$work/corpus" --speakers 4 --sentences 6 --video --video-size 64 --quiet
fi
# The clips (Actor_*/) and the pre-training videos of speakers 1-3, as links.
mkdir -p "$work/clips" "$work/videos-train"
for d in "$work"/corpus/Actor_*; do ln -sfn "$(realpath "$d")" "$work/clips/$(basename "$d")"; done
for v in "$work"/corpus/videos/*.mp4; do
  name=$(basename "$v" .mp4)
  actor=$((10#${name##*-}))
  [ "$actor" -eq "$heldout" ] && continue
  ln -sf "$(realpath "$v")" "$work/videos-train/$name.mp4"
  ln -sf "$(realpath "${v%.mp4}.wav")" "$work/videos-train/$name.wav"
done
if [ ! -f "$work/cache/index.json" ]; then
  "$ethead" prep av --input "$work/videos-train" --output "$work/cache" --face-size 32 --quiet
fi
sets=()
for s in ${EXTRA_SETS:-}; do sets+=(--set "$s"); done
av=() audio=()
for seed in 0 1 2; do
  for variant in av audio; do
    run=$work/runs/$variant-$seed
    extra=()
    [ "$variant" = audio ] && extra=(--set model.visual_branch=false)
    if [ ! -f "$work/enc/$variant-$seed/model.safetensors" ]; then
      resume=()
      [ -d "$run/checkpoints" ] && resume=(--resume)
      "$ethead" pretrain --config configs/mase_tiny.json --data "$work/cache" --output "$run" \
        --set train.seed=$seed --set train.steps="$steps" "${extra[@]}" "${sets[@]}" \
        "${resume[@]}" --quiet
      "$ethead" export-encoder --run "$run" --output "$work/enc/$variant-$seed" --quiet
    fi
  done
  av+=("$work/enc/av-$seed") audio+=("$work/enc/audio-$seed")
done
join() { local IFS=,; echo "$*"; }
"$probe" --data "$work/clips" --flame "$work/corpus/flame/model.npz" --heldout "$heldout" \
  --encoder "audio-visual=$(join "${av[@]}")" --encoder "audio-only=$(join "${audio[@]}")" \
  --random "random=configs/mase_tiny.json" --seeds 0,1,2 --output "$work/probe.json"
