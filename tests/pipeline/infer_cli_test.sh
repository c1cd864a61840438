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
