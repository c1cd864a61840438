"""Two `ethead train --distributed` processes (Gloo on the CPU) with half the
batch each end with the same parameters as one process with the whole batch.

usage: distributed_test.py <ethead> <source dir> [--device cuda] [--ranks N]

On a GPU machine `--device cuda --ranks 1` runs the NCCL process group as one
process (NCCL refuses two ranks on one GPU) against the plain run.
"""
import argparse
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile

import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("ethead")
ap.add_argument("src")
ap.add_argument("--device", default="cpu")
ap.add_argument("--ranks", type=int, default=2)
args = ap.parse_args()
ethead, src, ranks = args.ethead, args.src, args.ranks
tmp = tempfile.mkdtemp(prefix="ethead-dist-")
data = os.path.join(tmp, "data")
# Clips longer than a window (1.28 s): no padded frames, so every shard's
# loss is a mean over the same number of frames.
subprocess.check_call([sys.executable, os.path.join(src, "tests/train/make_clips.py"), data, "8",
                       "4", "1.6", "2.4"])
common = [ethead, "train", "--config", os.path.join(src, "tests/common/tiny_run.json"),
          "--data", data, "--quiet",
          "--set", "train.steps=5", "--set", "train.log_every=1",
          # A small learning rate: Adam turns the last-bit differences of two
          # summation orders in near-zero gradients into steps of size lr.
          "--set", "train.optimizer.warmup_steps=50",
          "--set", "model.face.dropout=0", "--set", "model.head.dropout=0",
          "--set", f"train.device={args.device}"]


def read_safetensors(path):
    with open(path, "rb") as f:
        n = struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        blob = f.read()
    out = {}
    for k, v in header.items():
        if k == "__metadata__":
            continue
        a, b = v["data_offsets"]
        dtype = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "BOOL": np.bool_}[v["dtype"]]
        out[k] = np.frombuffer(blob[a:b], dtype=dtype).reshape(v["shape"])
    return out


def final(run):
    d = os.path.join(run, "checkpoints")
    return read_safetensors(os.path.join(d, sorted(os.listdir(d))[-1], "model.safetensors"))


single = os.path.join(tmp, "single")
subprocess.run(common + ["--output", single], check=True)

with socket.socket() as s:
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
dist = os.path.join(tmp, "dist")
procs = []
for rank in range(ranks):
    env = dict(os.environ, RANK=str(rank), WORLD_SIZE=str(ranks), LOCAL_RANK=str(rank),
               MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), OMP_NUM_THREADS="1")
    procs.append(subprocess.Popen(common + ["--output", dist, "--distributed"], env=env,
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
for p in procs:
    out, _ = p.communicate(timeout=600)
    assert p.returncode == 0, out

a, b = final(single), final(dist)
assert a.keys() == b.keys()
worst = 0.0
for k in a:
    diff = float(np.max(np.abs(a[k].astype(np.float64) - b[k].astype(np.float64)))) if a[k].size else 0.0
    scale = float(np.max(np.abs(a[k]))) if a[k].size else 0.0
    # Relative to the tensor's scale, absolute below 1: what the assertion bounds.
    worst = max(worst, diff / max(scale, 1.0))
    assert diff <= 2e-5 * max(scale, 1.0), (k, diff, scale)
# Both runs logged every step.
log = [json.loads(l) for l in open(os.path.join(dist, "log.jsonl"))]
assert [r["step"] for r in log if r["type"] == "train"] == [1, 2, 3, 4, 5]
backend = "NCCL" if args.device.startswith("cuda") else "Gloo"
print(f"distributed_test: ok ({ranks} {backend} rank(s) on {args.device} = 1 process, "
      f"worst difference {worst:.2e} of max(|w|, 1), bound 2e-5)")
