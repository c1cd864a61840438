#!/bin/sh
# ethead infer as a user meets it: a folder with good, unreadable and empty
# files, a missing checkpoint, and a long WAV.
# usage: infer_cli_test.sh <ethead> <source dir> <python> [long-wav seconds]
set -eu
ethead=$1; src=$2; py=$3; long=${4:-3600}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$py" "$src/tests/train/make_clips.py" "$tmp/data" 4 11 1.2 2.0
"$ethead" train --config "$src/tests/common/tiny_run.json" --data "$tmp/data" \
    --output "$tmp/run" --quiet --set train.steps=2 --set train.batch=2 \
    > "$tmp/train.log" 2>&1

mkdir -p "$tmp/in/sub"
cp "$(find "$tmp/data" -name '*.wav' | sort | head -n 1)" "$tmp/in/a.wav"
cp "$(find "$tmp/data" -name '*.wav' | sort | tail -n 1)" "$tmp/in/sub/b.wav"
echo "not audio" > "$tmp/in/broken.wav"
: > "$tmp/in/empty.wav"
status=0
"$ethead" infer --checkpoint "$tmp/run" --input "$tmp/in" --output "$tmp/out" --sampler ddim \
    --steps 2 --device cpu --quiet > "$tmp/infer.log" 2>&1 || status=$?
[ "$status" -eq 1 ] || { cat "$tmp/infer.log"; echo "expected exit 1, got $status"; exit 1; }
grep -q "broken.wav" "$tmp/infer.log" && grep -q "empty.wav" "$tmp/infer.log" \
  || { cat "$tmp/infer.log"; echo "failures not named"; exit 1; }
[ -f "$tmp/out/a.npz" ] && [ -f "$tmp/out/sub/b.npz" ] || { echo "good files missing"; exit 1; }
[ ! -e "$tmp/out/broken.npz" ] || { echo "a broken input left an output"; exit 1; }

if "$ethead" infer --checkpoint "$tmp/nothing" --input "$tmp/in/a.wav" --output "$tmp/o2" \
    > "$tmp/missing.log" 2>&1; then echo "missing checkpoint accepted"; exit 1; fi
grep -q "nothing' does not exist" "$tmp/missing.log" || { cat "$tmp/missing.log"; exit 1; }

if "$ethead" infer --checkpoint "$tmp/run" --input "$tmp/in/a.wav" --output "$tmp/o3" \
    --sampler ddim --eta 1.5 > "$tmp/eta.log" 2>&1; then echo "eta 1.5 accepted"; exit 1; fi
grep -q "'eta' must be in \[0, 1\], got 1.5" "$tmp/eta.log" || { cat "$tmp/eta.log"; exit 1; }

# --distributed: 2 and 3 processes (torchrun's variables) share the batches of a
# folder out; every file is byte for byte what one process writes.
mkdir -p "$tmp/many"
for f in $(find "$tmp/data" -name '*.wav' | sort); do cp "$f" "$tmp/many/"; done
"$ethead" infer --checkpoint "$tmp/run" --input "$tmp/many" --output "$tmp/one" --sampler ddim \
    --steps 2 --device cpu --batch 3 --seed 4 --quiet > "$tmp/one.log" 2>&1 \
  || { cat "$tmp/one.log"; exit 1; }
for world in 2 3; do
  pids=""
  for rank in $(seq 0 $((world - 1))); do
    RANK=$rank WORLD_SIZE=$world LOCAL_RANK=$rank "$ethead" infer --distributed \
        --checkpoint "$tmp/run" --input "$tmp/many" --output "$tmp/shard$world" --sampler ddim \
        --steps 2 --device cpu --batch 3 --seed 4 --quiet > "$tmp/shard$world.$rank.log" 2>&1 &
    pids="$pids $!"
  done
  for p in $pids; do wait "$p" || { cat "$tmp"/shard$world.*.log; exit 1; }; done
  n=0
  for f in "$tmp"/one/*.npz; do
    cmp -s "$f" "$tmp/shard$world/$(basename "$f")" \
      || { echo "$world processes: $(basename "$f") differs from one process's"; exit 1; }
    n=$((n + 1))
  done
  [ "$n" -eq "$(ls "$tmp/many" | wc -l)" ] || { echo "$n sequences for $(ls "$tmp/many" | wc -l) files"; exit 1; }
  [ "$(ls "$tmp/shard$world" | grep -c npz)" -eq "$n" ] || { echo "$world processes: extra files"; exit 1; }
done

# Video and AAC in (ffmpeg's audio track): infer on an .m4a and an .mp4 is byte for byte infer
# on the same audio as WAV (the track as ffmpeg decodes it), a folder with clip.wav beside
# clip.mp4 generates the clip once, and a video without sound is an error naming it.
if command -v ffmpeg > /dev/null; then
  mkdir -p "$tmp/media" "$tmp/decoded" "$tmp/both"
  ff() { ffmpeg -nostdin -hide_banner -loglevel error -y "$@"; }
  ff -i "$tmp/in/a.wav" -c:a aac -b:a 96k "$tmp/media/a.m4a"
  ff -f lavfi -i color=c=gray:s=64x64:r=25 -i "$tmp/in/a.wav" -shortest -c:v mpeg4 -c:a aac \
      "$tmp/media/v.mp4"
  ff -f lavfi -i color=c=gray:s=64x64:r=25 -t 1 -c:v mpeg4 "$tmp/media/silent.mp4"
  ff -i "$tmp/media/a.m4a" -map 0:a:0 -c:a pcm_f32le "$tmp/decoded/a.wav"
  ff -i "$tmp/media/v.mp4" -map 0:a:0 -c:a pcm_f32le "$tmp/decoded/v.wav"
  status=0
  "$ethead" infer --checkpoint "$tmp/run" --input "$tmp/media" --output "$tmp/media_out" \
      --sampler ddim --steps 2 --device cpu --seed 5 --batch 1 --quiet > "$tmp/media.log" 2>&1 \
    || status=$?
  [ "$status" -eq 1 ] && grep -q "silent.mp4' has no audio track" "$tmp/media.log" \
    || { cat "$tmp/media.log"; echo "a video without sound: expected exit 1 naming it"; exit 1; }
  "$ethead" infer --checkpoint "$tmp/run" --input "$tmp/decoded" --output "$tmp/decoded_out" \
      --sampler ddim --steps 2 --device cpu --seed 5 --batch 1 --quiet > "$tmp/dec.log" 2>&1 \
    || { cat "$tmp/dec.log"; exit 1; }
  for n in a v; do
    cmp -s "$tmp/media_out/$n.npz" "$tmp/decoded_out/$n.npz" \
      || { echo "infer on $n's media file differs from infer on its audio as WAV"; exit 1; }
  done
  cp "$tmp/in/a.wav" "$tmp/both/a.wav"
  cp "$tmp/media/v.mp4" "$tmp/both/a.mp4"
  "$ethead" infer --checkpoint "$tmp/run" --input "$tmp/both" --output "$tmp/both_out" \
      --sampler ddim --steps 2 --device cpu --seed 5 --batch 1 --quiet > "$tmp/both.log" 2>&1 \
    || { cat "$tmp/both.log"; exit 1; }
  "$ethead" infer --checkpoint "$tmp/run" --input "$tmp/in/a.wav" --output "$tmp/wav_out/" \
      --sampler ddim --steps 2 --device cpu --seed 5 --batch 1 --quiet > "$tmp/wav.log" 2>&1 \
    || { cat "$tmp/wav.log"; exit 1; }
  [ "$(ls "$tmp/both_out" | grep -c npz)" -eq 1 ] && cmp -s "$tmp/both_out/a.npz" "$tmp/wav_out/a.npz" \
    || { ls "$tmp/both_out"; echo "clip.wav beside clip.mp4: not generated once from the WAV"; exit 1; }
fi

# A long WAV streams through its windows; the output has round(duration x 25) frames.
"$py" - "$tmp/long.wav" "$long" <<'PY'
import sys
import numpy as np
import soundfile as sf
n = int(float(sys.argv[2]) * 16000)
t = np.arange(n) / 16000
x = 0.2 * np.sin(2 * np.pi * 150 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 2.5 * t))
sf.write(sys.argv[1], x.astype(np.float32), 16000, subtype="PCM_16")
PY
"$ethead" infer --checkpoint "$tmp/run" --input "$tmp/long.wav" --output "$tmp/long" \
    --sampler ddim --steps 1 --device cpu --quiet > "$tmp/long.log" 2>&1 \
  || { cat "$tmp/long.log"; exit 1; }
"$py" -c "
import numpy as np, sys
d = np.load('$tmp/long/long.npz')
t = int(np.floor($long * 25 + 0.5))
assert d['exp'].shape == (t, 50), d['exp'].shape
assert np.isfinite(d['exp']).all()
"
echo "infer_cli_test: ok"
