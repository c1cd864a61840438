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
import zipfile

import numpy as np

FPS = 25
SEQUENCE_KEYS = ("exp", "jaw", "neck", "vertices")


def fail(msg):
    raise SystemExit(f"lead_in: {msg}")


def fresh_folder(path):
    if os.path.exists(path):
        fail(f"{path}: already exists (the output folder must be new)")
    os.makedirs(path)


def files_under(src, ext):
    """The files of that extension below `src`, sorted; none is an error."""
    files = sorted(glob.glob(os.path.join(src, "**", "*" + ext), recursive=True))
    if not files:
        fail(f"{src}: no {ext} files")
    return files


def mirrored(path, src, dst):
    """Where `path` (below `src`) goes below `dst`, its folder made."""
    out = os.path.join(dst, os.path.relpath(path, src))
    os.makedirs(os.path.dirname(out), exist_ok=True)
    return out


def read_wav(path):
    """(rate, 16-bit mono PCM bytes) of one WAV file, checked."""
    try:
        with wave.open(path) as w:
            if w.getsampwidth() != 2 or w.getnchannels() != 1:
                fail(f"{path}: expected 16-bit mono PCM")
            rate = w.getframerate()
            audio = w.readframes(w.getnframes())
    except (wave.Error, EOFError, OSError) as e:
        fail(f"{path}: not a readable WAV file ({e})")
    if rate % FPS:
        fail(f"{path}: {rate} Hz is not a whole number of samples per frame at {FPS} fps")
    return rate, audio


def pad(src, dst, frames):
    wavs = files_under(src, ".wav")
    clips = [(path, *read_wav(path)) for path in wavs]  # all checked before anything is written
    fresh_folder(dst)
    for path, rate, audio in clips:
        out = mirrored(path, src, dst)
        with wave.open(out, "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(rate)
            w.writeframes(bytes(2 * frames * (rate // FPS)) + audio)
        npz = path[: -len(".wav")] + ".npz"
        if os.path.exists(npz):
            shutil.copyfile(npz, out[: -len(".wav")] + ".npz")
    print(f"lead_in pad: {len(wavs)} clip(s) behind {frames} frames of silence -> {dst}")


def read_trimmed(path, frames):
    """The arrays of one sequence file without the first `frames` frames of its sequences."""
    try:
        z = np.load(path)
        if not isinstance(z, np.lib.npyio.NpzFile):
            fail(f"{path}: not a readable .npz file (a single array, not an archive)")
        with z:
            d = dict(z)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        fail(f"{path}: not a readable .npz file ({e})")
    for key in SEQUENCE_KEYS:
        if key not in d:
            continue
        if len(d[key]) <= frames:
            fail(f"{path}: '{key}' has {len(d[key])} frames, not more than --frames {frames}")
        d[key] = d[key][frames:]
    return d


def trim(src, dst, frames):
    files = files_under(src, ".npz")
    sequences = [(path, read_trimmed(path, frames)) for path in files]  # all checked first
    fresh_folder(dst)
    for path, d in sequences:
        np.savez(mirrored(path, src, dst), **d)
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
