"""Writes a small folder of 3D clips in the docs/design.md format for the training
tests: <out>/Actor_AA/<RAVDESS name>.wav (16 kHz, a voiced tone whose
loudness and pitch move) and .npz (exp, jaw, neck, shape, fps = 25) whose
jaw and first expression follow the loudness and whose head nods slowly.
Lengths are round(duration * 25) frames, as the loader requires.

usage: make_clips.py <out> <clips> [seed] [min_s] [max_s]
"""
import os
import sys

import numpy as np
import wave

out, n = sys.argv[1], int(sys.argv[2])
seed = int(sys.argv[3]) if len(sys.argv) > 3 else 0
lo = float(sys.argv[4]) if len(sys.argv) > 4 else 1.5
hi = float(sys.argv[5]) if len(sys.argv) > 5 else 3.0
rng = np.random.default_rng(seed)
for i in range(n):
    actor = 1 + i % 4
    folder = os.path.join(out, f"Actor_{actor:02d}")
    os.makedirs(folder, exist_ok=True)
    name = f"03-01-{1 + i % 8:02d}-01-{1 + i // 8 % 2:02d}-{1 + i // 16 % 2:02d}-{actor:02d}"
    dur = lo + rng.random() * (hi - lo)
    samples = int(dur * 16000)
    t = np.arange(samples) / 16000
    phase = rng.random() * 6
    env = 0.5 + 0.5 * np.sin(2 * np.pi * 3 * t + phase)
    f0 = 110 + 20 * actor + 30 * np.sin(2 * np.pi * 0.7 * t)
    x = 0.3 * env * np.sin(2 * np.pi * np.cumsum(f0) / 16000) + 0.005 * rng.standard_normal(samples)
    # 16-bit PCM through the standard library (GPU hosts may lack python-soundfile).
    pcm = np.clip(np.round(x * 32767), -32768, 32767).astype("<i2")
    with wave.open(os.path.join(folder, name + ".wav"), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(pcm.tobytes())
    frames = int(np.floor(samples / 16000 * 25 + 0.5))
    tt = np.arange(frames) / 25
    e = 0.5 + 0.5 * np.sin(2 * np.pi * 3 * tt + phase)
    exp = np.zeros((frames, 50), np.float32)
    exp[:, 0] = 2 * e - 1
    exp[:, 1] = 0.5 * np.sin(2 * np.pi * 0.7 * tt)
    jaw = np.zeros((frames, 3), np.float32)
    jaw[:, 0] = 0.25 * e
    neck = np.zeros((frames, 3), np.float32)
    neck[:, 0] = 0.08 * np.sin(2 * np.pi * 0.5 * tt + phase)
    neck[:, 1] = 0.05 * np.cos(2 * np.pi * 0.3 * tt)
    shape = (0.3 * rng.standard_normal(100)).astype(np.float32)
    np.savez(os.path.join(folder, name + ".npz"), exp=exp, jaw=jaw, neck=neck, shape=shape,
             fps=np.float64(25))
