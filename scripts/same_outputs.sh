#!/usr/bin/env bash
# Fixed-seed outputs of two ethead binaries, compared: a refactor that claims
# "no change in behaviour" runs this with the binary before and after.
#   scripts/same_outputs.sh <old ethead> <new ethead> [work folder]
# Both binaries train the tiny configuration on the same synthetic corpus,
# generate from the old run's checkpoint with `infer` and `stream`, and
# the outputs are compared: sequences and streamed frames byte for byte, the
# checkpoints' tensors bit for bit (their safetensors headers may differ in
# metadata such as the format version), state.json and config.json exactly,
# log.jsonl exactly except the timing fields (steps_per_s, seconds).
set -euo pipefail
old=$(realpath "$1")
new=$(realpath "$2")
work=${3:-$(mktemp -d -t ethead-same-XXXXXX)}
src=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-/usr/bin/python3}  
mkdir -p "$work"
cd "$work"
export ETHEAD_LOG_LEVEL=warn
[ -d corpus ] || "$old" synth --output corpus --speakers 2 --sentences 2 --seed 0 --quiet
for b in old new; do
  bin=${!b}
  rm -rf "run_$b" "infer_$b"
  "$bin" train --quiet --config "$src/tests/common/tiny_run.json" --data corpus --val corpus \
    --output "run_$b" --set train.steps=12 --set train.log_every=2 \
    --set train.checkpoint_every=6 --set train.validate_every=12 --set train.device=cpu
  "$bin" infer --quiet --checkpoint run_old --input corpus --output "infer_$b" --sampler ddim \
    --steps 5 --device cpu --seed 3
  # A WAV alone (no <name>.npz beside it): the stream's head is the mean head.
  cp "$(find corpus -name "*.wav" | sort | head -1)" lone.wav
  "$bin" stream --checkpoint run_old --input lone.wav --sampler ddim --steps 5 --device cpu \
    --seed 3 --summary-only > "stream_$b.jsonl" 2> /dev/null
done
"$py" - "$work" <<'PY'
import json, os, struct, sys
import numpy as np
w = sys.argv[1]
def tensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        h = json.loads(f.read(n)); blob = f.read()
    h.pop("__metadata__", None)
    return {k: (v["dtype"], v["shape"], blob[v["data_offsets"][0]:v["data_offsets"][1]]) for k, v in h.items()}
bad = []
ck = "checkpoints"
for step in sorted(os.listdir(f"{w}/run_old/{ck}")):
    a, b = f"{w}/run_old/{ck}/{step}", f"{w}/run_new/{ck}/{step}"
    for f in ("model.safetensors", "optimizer.safetensors"):
        if tensors(f"{a}/{f}") != tensors(f"{b}/{f}"): bad.append(f"{step}/{f}")
    for f in ("state.json", "config.json"):
        if json.load(open(f"{a}/{f}")) != json.load(open(f"{b}/{f}")): bad.append(f"{step}/{f}")
def log(p):
    out = []
    for line in open(p):
        r = json.loads(line)
        for k in ("steps_per_s", "seconds"): r.pop(k, None)
        out.append(r)
    return out
if log(f"{w}/run_old/log.jsonl") != log(f"{w}/run_new/log.jsonl"): bad.append("log.jsonl")
n = 0
for root, _, files in os.walk(f"{w}/infer_old"):
    for f in files:
        if not f.endswith(".npz"): continue
        p = os.path.join(root, f); q = p.replace("infer_old", "infer_new")
        n += 1
        if open(p, "rb").read() != open(q, "rb").read(): bad.append(q)
if open(f"{w}/stream_old.jsonl", "rb").read() != open(f"{w}/stream_new.jsonl", "rb").read():
    bad.append("stream.jsonl")
print("same_outputs:", "DIFFER: " + ", ".join(bad) if bad else
      f"identical (checkpoints, log, {n} inferred sequences, streamed frames)")
sys.exit(1 if bad else 0)
PY
