"""`ethead prep 3d` end to end: the cache it writes (docs/talking-head.md, "Data"), checked
against facts computed here from the WAV files, then `ethead train --cache` against the same
run computing the features on load.

- one <cache>/<clip>.npz per clip, holding exactly `content` (T, 512) and `emotion` (T, 19),
  float32, T = round(duration x 25) frames; <cache>/features.json, the run's features config;
- content: the `mel` source, four 10 ms log-Mel frames stacked per motion frame, recomputed
  with torchaudio.transforms.MelSpectrogram from configs/features.json's parameters (the bounds
  tests/audio/mel_test.cc holds the Mel to against torchaudio);
- emotion: the `prosody` source's first value, log2(F0 / 100 Hz), against the pitch
  tests/train/make_clips.py synthesised (110 + 20 actor + 30 sin(2 pi 0.7 t) Hz);
- training with --cache reads those features instead of computing them, and nothing else
  differs: the log's losses, gradient norms and learning rates are equal, bit for bit, and so
  are the checkpoints' weights (the features are float32 both ways and npz keeps them exactly);
  changing a cached clip's features changes the losses, so the cache is what was read;
- a cache made with other features, or missing a clip, is refused with a message naming it.

usage: prep_test.py <ethead> <source dir>
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
import wave

import numpy as np
import torch
import torchaudio

# 128 HTK bands over 257 FFT bins leave a low filter empty (configs/features.json's choice).
warnings.filterwarnings("ignore", "At least one mel filterbank has all zero values")

ethead, src = sys.argv[1], sys.argv[2]
tmp = tempfile.mkdtemp(prefix="ethead-prep-")
data, cache = os.path.join(tmp, "data"), os.path.join(tmp, "cache")
config = os.path.join(src, "tests/common/tiny_run.json")


def run(*args, ok=True):
    r = subprocess.run([ethead, *args], capture_output=True, text=True)
    if ok and r.returncode != 0:
        sys.exit(f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout}{r.stderr}")
    return r


try:
    subprocess.check_call([sys.executable, os.path.join(src, "tests/train/make_clips.py"), data,
                           "4", "3", "1.2", "2.2"])
    r = run("prep", "3d", "--config", config, "--data", data, "--output", cache, "--device", "cpu",
            "--quiet")
    assert f"4 clip(s): features in '{cache}'" in r.stdout, r.stdout

    # --- what the cache holds ---------------------------------------------------------------
    clips = sorted(os.path.relpath(os.path.join(d, f), data)[:-4]
                   for d, _, files in os.walk(data) for f in files if f.endswith(".wav"))
    assert len(clips) == 4, clips
    written = sorted(os.path.relpath(os.path.join(d, f), cache)
                     for d, _, files in os.walk(cache) for f in files)
    # .ethead-output: the marker of a folder ethead wrote (docs/reliability.md).
    assert written == sorted([c + ".npz" for c in clips] + ["features.json", ".ethead-output"]), \
        written
    features = json.load(open(os.path.join(cache, "features.json")))
    assert features["content"] == "mel" and features["emotion"] == "prosody", features
    assert features["fps"] == 25, features

    mel_cfg = json.load(open(os.path.join(src, "configs/features.json")))["mel"]
    # The model's front end is the one configs/features.json describes (its defaults).
    assert features["front_end"]["mel"] == mel_cfg, features["front_end"]
    assert (mel_cfg["mel_scale"], mel_cfg["window"], mel_cfg["norm"]) == ("htk", "hann", None)
    torch.set_num_threads(1)
    mel = torchaudio.transforms.MelSpectrogram(
        sample_rate=mel_cfg["sample_rate"], n_fft=mel_cfg["n_fft"],
        win_length=mel_cfg["win_length"], hop_length=mel_cfg["hop_length"],
        f_min=mel_cfg["f_min"], f_max=mel_cfg["f_max"], n_mels=mel_cfg["n_mels"],
        window_fn=torch.hann_window, power=mel_cfg["power"], center=mel_cfg["center"],
        pad_mode=mel_cfg["pad_mode"], mel_scale="htk").to(torch.float64)
    bands = mel_cfg["n_mels"]
    worst_rel = worst_abs = 0.0
    f0_errors = []
    for c in clips:
        with wave.open(os.path.join(data, c + ".wav")) as w:
            assert (w.getframerate(), w.getnchannels(), w.getsampwidth()) == (16000, 1, 2)
            pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
        frames = int(np.floor(len(pcm) * 25 / 16000 + 0.5))
        z = np.load(os.path.join(cache, c + ".npz"))
        assert sorted(z.files) == ["content", "emotion"], (c, z.files)
        content, emotion = z["content"], z["emotion"]
        assert content.dtype == np.float32 and emotion.dtype == np.float32, c
        assert content.shape == (frames, 4 * bands), (c, content.shape, frames)
        assert emotion.shape == (frames, 19), (c, emotion.shape, frames)
        assert np.isfinite(content).all() and np.isfinite(emotion).all(), c

        # Motion frame t (40 ms) stacks the 10 ms log-Mel rows 4t - 1 ... 4t + 2 (clamped).
        x = torch.from_numpy(pcm.astype(np.float64) / 32768)
        logmel = torch.log(mel(x) + mel_cfg["log_offset"]).T.numpy()  # (rows, bands)
        rows = np.clip(4 * np.arange(frames)[:, None] - 1 + np.arange(4)[None, :], 0,
                       len(logmel) - 1)
        want = logmel[rows].reshape(frames, 4 * bands)
        err = np.abs(content.astype(np.float64) - want)
        worst_rel = max(worst_rel, (err / np.maximum(np.abs(want), 1.0)).max())
        worst_abs = max(worst_abs, err.max())

        # log2(F0 / 100 Hz) on voiced frames, against the synthesised pitch at the centre of the
        # frame's four 10 ms rows.
        actor = int(c.split("/")[0].split("_")[1])
        t = (4 * np.arange(frames) + 0.5) * 0.01
        true = np.log2((110 + 20 * actor + 30 * np.sin(2 * np.pi * 0.7 * t)) / 100)
        voiced = (emotion[:, 1] > 0.5) & (emotion[:, 0] != 0)
        assert voiced.mean() > 0.5, (c, voiced.mean())
        f0_errors.append(np.abs(emotion[voiced, 0] - true[voiced]))
    print(f"content vs torchaudio: log-Mel rel. error {worst_rel:.2g}, abs {worst_abs:.2g}")
    assert worst_rel <= 1e-4 and worst_abs <= 2e-3, (worst_rel, worst_abs)
    f0_errors = np.concatenate(f0_errors)
    print(f"log2 F0 error on voiced frames: median {np.median(f0_errors):.3g}, "
          f"95th percentile {np.percentile(f0_errors, 95):.3g} octaves")
    assert np.median(f0_errors) < 0.01 and np.percentile(f0_errors, 95) < 0.05, f0_errors

    # --- training from the cache ------------------------------------------------------------
    common = ["--config", config, "--data", data, "--quiet", "--set", "train.steps=4",
              "--set", "train.log_every=1", "--set", "train.checkpoint_every=4",
              "--set", "train.backbones=frozen"]
    run("train", *common, "--output", os.path.join(tmp, "computed"))
    run("train", *common, "--output", os.path.join(tmp, "cached"), "--cache", cache)

    def train_records(name):
        recs = [json.loads(l) for l in open(os.path.join(tmp, name, "log.jsonl"))]
        recs = [r for r in recs if r["type"] == "train"]
        for r in recs:
            del r["steps_per_s"]  # a timing
        return recs

    a, b = train_records("computed"), train_records("cached")
    assert [r["step"] for r in a] == [1, 2, 3, 4], a
    assert a == b, (a, b)
    ck = os.path.join("checkpoints", "step_00000004", "model.safetensors")
    assert open(os.path.join(tmp, "computed", ck), "rb").read() == \
        open(os.path.join(tmp, "cached", ck), "rb").read(), "the weights differ"
    print("train --cache: losses " + ", ".join(f"{r['loss']['total']:.6g}" for r in b))
    # ... and the features do come from the cache: changed cached values change the losses.
    changed = os.path.join(tmp, "changed")
    shutil.copytree(cache, changed)
    z = dict(np.load(os.path.join(changed, clips[0] + ".npz")))
    z["content"] = z["content"][::-1].copy()  # the frames in reverse order
    np.savez(os.path.join(changed, clips[0] + ".npz"), **z)
    run("train", *common, "--output", os.path.join(tmp, "changed_run"), "--cache", changed,
        "--set", "train.steps=2")
    d = train_records("changed_run")
    assert len(d) == 2 and all(x["loss"] != y["loss"] for x, y in zip(a, d)), (a[:2], d)

    # --- caches that do not fit -------------------------------------------------------------
    r = run("train", *common, "--output", os.path.join(tmp, "other"), "--cache", cache,
            "--set", "model.features.fps=30", ok=False)
    assert r.returncode != 0 and "was made with other features" in r.stderr, r.stderr
    os.remove(os.path.join(cache, clips[1] + ".npz"))
    r = run("train", *common, "--output", os.path.join(tmp, "missing"), "--cache", cache, ok=False)
    assert r.returncode != 0 and os.path.join(cache, clips[1] + ".npz") in r.stderr, r.stderr
    print("prep_test: ok")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
