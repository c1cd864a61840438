"""`ethead masks` against the masking statistics issue #20 asks for.

usage: masks_cli_test.py ETHEAD CONFIG

Writes a synthetic voiced clip whose F0 glides (so the time patches have
distinct saliencies), draws 2,000 masks through the CLI and checks, from the
written .npz alone: exactly round(0.6 N) patches per draw; with the uniform
weight at 0 the per-time-patch masking frequency rises with the patch saliency
(Spearman >= 0.9); with the saliency weight at 0 (uniform_weight = 1 and the
"uniform" variant) max/min frequency <= 1.2; every time patch's frequency is
the same along frequency (within 5 binomial standard errors); the visual ratio
is start + (end - start) * step / total. Also the errors: a clip shorter than
one window, a patch grid that does not divide the window.
"""
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import scipy.io.wavfile
import scipy.stats

ethead, config = sys.argv[1], sys.argv[2]
model = json.load(open(config))["model"]
tmp = tempfile.mkdtemp()
sr = 16000


def voiced(seconds):
    t = np.arange(int(seconds * sr)) / sr
    f0 = 110.0 * np.exp(0.9 * (t / seconds) ** 2)  # convex glide: distinct |z| per patch
    phase = 2 * np.pi * np.cumsum(f0) / sr
    x = sum(np.sin(k * phase) / k for k in range(1, 12))
    return (0.3 * x / np.abs(x).max()).astype(np.float32)


wav = os.path.join(tmp, "glide.wav")
scipy.io.wavfile.write(wav, sr, voiced(3.0))


def run(name, *extra, ok=True):
    out = os.path.join(tmp, name + ".npz")
    cmd = [ethead, "masks", "--config", config, "--input", wav, "--draws", "2000", "--seed", "7",
           "--output", out, *extra]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if ok and r.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{r.stdout}{r.stderr}")
    return (np.load(out) if ok else None), r


mel_frames = model["window_frames"] * 4
tp = mel_frames // model["audio"]["patch_time"]
fp = model["audio"]["mel"]["n_mels"] // model["audio"]["patch_freq"]
n = tp * fp
k = int(np.floor(model["masking"]["audio_mask_ratio"] * n + 0.5))
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


steps = [0, 2500, 5000, 10000]
emo, _ = run("emotion", "--set", "model.masking.uniform_weight=0", "--steps",
             ",".join(map(str, steps)), "--total-steps", "10000")
mask = emo["audio_mask"]
check(mask.dtype == np.bool_ and mask.shape == (2000, tp, fp), f"audio_mask shape {mask.shape}")
check(bool((mask.reshape(2000, -1).sum(1) == k).all()), f"exactly {k} of {n} masked per draw")
sal = emo["patch_saliency"]
check(sal.shape == (tp,) and len(np.unique(sal)) >= tp - 1, f"patch saliency distinct: {sal}")
freq = mask.mean(0)  # (tp, fp)
rho = scipy.stats.spearmanr(freq.mean(1), sal).correlation
check(rho >= 0.9, f"Spearman(frequency, saliency) = {rho:.3f} >= 0.9 (uniform weight 0)")
se = np.sqrt(freq * (1 - freq) / 2000) + 1e-3
dev = np.abs(freq - freq.mean(1, keepdims=True)) / se
check(dev.max() <= 5, f"constant along frequency: max deviation {dev.max():.2f} standard errors")
m = model["masking"]
want = [m["visual_ratio_start"] + (m["visual_ratio_end"] - m["visual_ratio_start"]) * s / 10000
        for s in steps]
check(np.allclose(emo["visual_ratio"], want, atol=1e-12) and int(emo["total_steps"]) == 10000
      and list(emo["steps"]) == steps, f"visual ratio {emo['visual_ratio']} == {want}")

for name, extra in [("mixture_u1", ["--set", "model.masking.uniform_weight=1"]),
                    ("uniform", ["--set", "model.masking.audio_masking=uniform"])]:
    u, _ = run(name, *extra)
    f = u["audio_mask"].mean(0)
    check(bool((u["audio_mask"].reshape(2000, -1).sum(1) == k).all()), f"{name}: exactly {k}")
    check(f.max() / f.min() <= 1.2, f"{name}: max/min frequency {f.max() / f.min():.3f} <= 1.2")

# Errors: too short a clip; a patch grid that does not divide the window.
scipy.io.wavfile.write(os.path.join(tmp, "short.wav"), sr, voiced(1.0))
r = subprocess.run([ethead, "masks", "--config", config, "--input", os.path.join(tmp, "short.wav"),
                    "--output", os.path.join(tmp, "short.npz")], capture_output=True, text=True)
check(r.returncode == 1 and "short.wav" in r.stderr and "window needs" in r.stderr
      and not os.path.exists(os.path.join(tmp, "short.npz")), f"short clip: {r.stderr.strip()}")
_, r = run("badgrid", "--set", "model.audio.patch_time=15", ok=False)
check(r.returncode == 1 and "audio.patch_time = 15" in r.stderr, f"bad grid: {r.stderr.strip()}")

sys.exit(1 if failures else 0)
