#!/usr/bin/env python3
"""Put silence before every clip of a folder, and take it off the generated sequences again.

  lead_in.py pad  <clip folder> <output folder> --frames K
  lead_in.py trim <prediction folder> <output folder> --frames K

`pad` writes, for every <name>.wav (16-bit mono PCM) under the clip folder, the same audio
behind K motion frames (K x rate / 25 samples) of digital silence, mirroring the folder's
layout, and copies the <name>.npz beside it, from which `ethead infer` takes the subject's
shape. `trim` drops the first K frames of the exp, jaw, neck (and vertices) arrays of every
generated .npz, so the sequences line up with the original clips again and `ethead eval` or
window_borders.py can score them against the ground truth.

docs/ethead.md ("Smoothness") uses it to ask whether the head's jerk at the speech onset comes
with the speech or with the first window: the same speech, later in the sequence.
Neither command writes into an existing output folder.
"""
import argparse
import glob
import os
import shutil
import sys
import wave

import numpy as np

FPS = 25
SEQUENCE_KEYS = ("exp", "jaw", "neck", "vertices")


def fail(msg):
    raise SystemExit(f"lead_in: {msg}")


def fresh_folder(path):
    if os.path.exists(path):
        fail(f"{path}: already exists (the output folder must be new)")
    os.makedirs(path)


def pad(src, dst, frames):
    wavs = sorted(glob.glob(os.path.join(src, "**", "*.wav"), recursive=True))
    if not wavs:
        fail(f"{src}: no .wav files")
    clips = []  # every input read and checked before the output folder is made
    for path in wavs:
        with wave.open(path) as w:
            if w.getsampwidth() != 2 or w.getnchannels() != 1:
                fail(f"{path}: expected 16-bit mono PCM")
            rate = w.getframerate()
            if rate % FPS:
                fail(f"{path}: {rate} Hz is not a whole number of samples per frame at {FPS} fps")
            clips.append((path, rate, w.readframes(w.getnframes())))
    fresh_folder(dst)
    for path, rate, audio in clips:
        out = os.path.join(dst, os.path.relpath(path, src))
        os.makedirs(os.path.dirname(out), exist_ok=True)
        with wave.open(out, "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(rate)
            w.writeframes(bytes(2 * frames * (rate // FPS)) + audio)
        npz = path[: -len(".wav")] + ".npz"
        if os.path.exists(npz):
            shutil.copyfile(npz, out[: -len(".wav")] + ".npz")
    print(f"lead_in pad: {len(wavs)} clip(s) behind {frames} frames of silence -> {dst}")


def trim(src, dst, frames):
    files = sorted(glob.glob(os.path.join(src, "**", "*.npz"), recursive=True))
    if not files:
        fail(f"{src}: no .npz files")
    sequences = []  # every input read and checked before the output folder is made
    for path in files:
        d = dict(np.load(path))
        for key in SEQUENCE_KEYS:
            if key not in d:
                continue
            if len(d[key]) <= frames:
                fail(f"{path}: '{key}' has {len(d[key])} frames, not more than --frames {frames}")
            d[key] = d[key][frames:]
        sequences.append((path, d))
    fresh_folder(dst)
    for path, d in sequences:
        out = os.path.join(dst, os.path.relpath(path, src))
        os.makedirs(os.path.dirname(out), exist_ok=True)
        np.savez(out, **d)
    print(f"lead_in trim: {len(files)} sequence(s) without their first {frames} frames -> {dst}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("command", choices=("pad", "trim"))
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--frames", type=int, required=True)
    a = ap.parse_args()
    if a.frames < 1:
        fail(f"--frames {a.frames}: must be at least 1")
    (pad if a.command == "pad" else trim)(a.src, a.dst, a.frames)


if __name__ == "__main__":
    sys.exit(main())
