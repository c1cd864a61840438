"""Fake face-tracker outputs made from synthetic-corpus clips (`ethead synth`), written
with numpy and scipy only: an independent path from the C++ reader and converter.

A clip's 25 fps ground truth (exp, jaw, neck, shape) is resampled to the video rate
(30 fps by default, round(duration x fps) frames; scipy's Slerp for rotations, np.interp
for coefficients), the neck rotation becomes the tracker's global rotation, and tracker
noise, lost frames (valid = False with garbage values), non-finite frames, implausible
jumps and long gaps are added as asked. Written as SMIRK's or EMOCA's arrays
(docs/real-data.md).
"""
import os
import shutil
import subprocess
import wave

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

RATE = 16000


def read_wav(path):
    with wave.open(path, "rb") as w:
        assert w.getframerate() == RATE and w.getnchannels() == 1 and w.getsampwidth() == 2
        return np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64) / 32767


def write_wav(path, x, rate=RATE):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes((np.clip(x, -1, 1) * 32767).round().astype("<i2").tobytes())


def load_clip(npz, wav):
    z = np.load(npz)
    return {k: z[k].astype(np.float64) for k in ("exp", "jaw", "neck", "shape")}, read_wav(wav)


def sample_gt(gt, times):
    """The ground truth at `times` seconds (clamped to the clip): linear / slerp."""
    t = gt["exp"].shape[0]
    p = np.clip(np.asarray(times) * 25.0, 0, t - 1)
    out = {"exp": np.stack([np.interp(p, np.arange(t), gt["exp"][:, c]) for c in range(50)], 1)}
    for k in ("jaw", "neck"):
        out[k] = Slerp(np.arange(t), Rotation.from_rotvec(gt[k]))(p).as_rotvec()
    return out


def track(gt, samples, fps=30.0, rng=None, noise=True, lost=(), nonfinite=(), jumps=(),
          gaps=()):
    """Tracker frames at `fps` for a clip with `samples` audio samples.

    lost / nonfinite / jumps: frame indices; gaps: (first, count) runs of lost frames.
    Returns dict(rotation, jaw, exp, shape (N, 300), valid) at the video rate.
    """
    rng = rng or np.random.default_rng(0)
    n = int(round(samples / RATE * fps))
    s = sample_gt(gt, np.arange(n) / fps)
    rot, jaw, exp = s["neck"], s["jaw"], s["exp"]
    if noise:  # tracker jitter: 0.15 degree rotations, 0.02 expression units
        jitter = lambda r: (Rotation.from_rotvec(rng.normal(0, np.radians(0.15), r.shape)) *
                            Rotation.from_rotvec(r)).as_rotvec()
        rot, jaw = jitter(rot), jitter(jaw)
        exp = exp + rng.normal(0, 0.02, exp.shape)
    shape = np.concatenate([np.tile(gt["shape"].reshape(1, 100), (n, 1)) +
                            (rng.normal(0, 0.01, (n, 100)) if noise else 0),
                            rng.normal(0, 0.3, (n, 200))], 1)
    valid = np.ones(n, bool)
    for i in lost:
        valid[i] = False
        rot[i], exp[i] = rng.normal(0, 2, 3), rng.normal(0, 5, 50)  # garbage the flag hides
    for first, count in gaps:
        valid[first:first + count] = False
        rot[first:first + count] = 0
    for i in nonfinite:
        exp[i, 3] = np.nan
        rot[i, 1] = np.inf
    for i in jumps:  # a tracker flip: 40 degrees off for one frame
        rot[i] = (Rotation.from_rotvec([0, np.radians(40), 0]) *
                  Rotation.from_rotvec(rot[i])).as_rotvec()
    return {"rotation": rot, "jaw": jaw, "exp": exp, "shape": shape, "valid": valid, "fps": fps}


def save(path, f, fmt, with_fps=True, rng=None, **override):
    """Writes tracker frames `f` as `fmt` ("smirk" or "emoca"); `override` replaces or
    (with value None) removes arrays by name."""
    rng = rng or np.random.default_rng(1)
    n = f["exp"].shape[0]
    if fmt == "smirk":
        a = {"pose_params": f["rotation"], "cam": rng.normal(0, 1, (n, 3)),
             "shape_params": f["shape"], "expression_params": f["exp"],
             "jaw_params": f["jaw"], "eyelid_params": rng.uniform(0, 1, (n, 2))}
    else:
        a = {"pose": np.concatenate([f["rotation"], f["jaw"]], 1), "exp": f["exp"],
             "shape": f["shape"][:, :100], "cam": rng.normal(0, 1, (n, 3))}
    a = {k: v.astype(np.float32) for k, v in a.items()}
    a["valid"] = f["valid"]
    if with_fps:
        a["fps"] = np.array(f["fps"])
    for k, v in override.items():
        if v is None:
            a.pop(k, None)
        else:
            a[k] = v
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savez(path, **a)


def corpus_clips(corpus):
    """(stem, npz, wav) of every clip of a synthetic corpus, sorted."""
    out = []
    for d, _, files in os.walk(corpus):
        for f in files:
            if f.endswith(".npz") and os.path.exists(os.path.join(d, f[:-4] + ".wav")):
                out.append((f[:-4], os.path.join(d, f), os.path.join(d, f[:-4] + ".wav")))
    return sorted(out)


def make_video(path, wav=None, fps=30, seconds=None):
    """A tiny video (MPEG-4 part 2) with the WAV as its AAC audio track, or without audio."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    cmd = ["ffmpeg", "-nostdin", "-loglevel", "error", "-y", "-f", "lavfi", "-i",
           f"color=c=gray:s=32x32:r={fps}" + (f":d={seconds}" if seconds else "")]
    if wav:
        cmd += ["-i", wav, "-shortest", "-c:a", "aac"]
    cmd += ["-c:v", "mpeg4", path]
    subprocess.run(cmd, check=True)


def make_m4a(path, wav):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    subprocess.run(["ffmpeg", "-nostdin", "-loglevel", "error", "-y", "-i", wav, "-c:a", "aac",
                    "-b:a", "64k", path], check=True)


def copy(src, dst):
    os.makedirs(os.path.dirname(dst), exist_ok=True)
    shutil.copyfile(src, dst)


def angle_deg(a, b):
    """Per-frame angle between rotations a (T, 3) and b (T, 3), degrees."""
    return np.degrees((Rotation.from_rotvec(a).inv() * Rotation.from_rotvec(b)).magnitude())
