"""`ethead import` on known motion: synthetic-corpus clips (25 fps ground truth) written as
SMIRK and EMOCA tracker outputs at 30 fps by tests/real/tracker_fakes.py (the neck carried by
the global rotation, tracker noise, lost frames with garbage values, non-finite frames, a
40-degree one-frame flip, and in one clip a 0.6 s gap), converted back and compared with the
ground truth at 25 fps:

- frame counts exact: round(audio duration x 25), for whole clips and for the parts of the
  split clip (the audio of a part is its stretch of the video);
- bounds (docs/real-data.md): expression RMS error < 0.05 (the tracker noise is 0.02 a frame,
  the ground-truth expression RMS ~0.5), neck angle error mean < 0.3 and max < 1 degree, jaw
  angle error mean < 0.5 degree;
- the long-gap clip becomes two parts with --set long_gap=split (each within the same
  bounds against the ground truth from its start) and is skipped, with the reason in
  import.json, with long_gap=drop;
- neck_relative_to_median: the neck is the ground truth relative to the tracked frames'
  median pose (lower median of each axis-angle component, computed here);
- EMOCA without fps in the files needs --video-fps; without it, an error naming the file and
  'fps'.

usage: roundtrip_test.py <ethead> <source dir> <corpus>
(<corpus>: `ethead synth --speakers 1 --sentences 2`, made by the real.corpus test)
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
from scipy.spatial.transform import Rotation

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import tracker_fakes as tf  # noqa: E402

ethead, src, corpus = sys.argv[1], sys.argv[2], sys.argv[3]
tmp = tempfile.mkdtemp(prefix="ethead-roundtrip-")


def run(*args, ok=True):
    r = subprocess.run([ethead, *args], capture_output=True, text=True)
    if ok and r.returncode != 0:
        sys.exit(f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout}{r.stderr}")
    return r


def check_clip(out_dir, name, gt, start=0.0, samples=None, label=""):
    z = np.load(os.path.join(out_dir, name + ".npz"))
    wav = tf.read_wav(os.path.join(out_dir, name + ".wav"))
    if samples is not None:
        assert len(wav) == samples, (name, len(wav), samples)
    t = int(round(len(wav) / tf.RATE * 25))
    assert z["exp"].shape == (t, 50), (name, z["exp"].shape, t)
    assert float(z["fps"]) == 25.0
    want = tf.sample_gt(gt, start + np.arange(t) / 25.0)
    e_rms = float(np.sqrt(np.mean((z["exp"] - want["exp"]) ** 2)))
    neck = tf.angle_deg(z["neck"], want["neck"])
    jaw = tf.angle_deg(z["jaw"], want["jaw"])
    assert np.abs(z["shape"] - gt["shape"]).max() < 0.02, name
    print(f"  {label}{name}: {t} frames, exp rms {e_rms:.4f}, neck mean {neck.mean():.3f} "
          f"max {neck.max():.3f} deg, jaw mean {jaw.mean():.3f} deg")
    assert e_rms < 0.05, (name, e_rms)
    assert neck.mean() < 0.3 and neck.max() < 1.0, (name, neck.mean(), neck.max())
    assert jaw.mean() < 0.5, (name, jaw.mean())
    return z


try:
    # The five longest clips (2.5-2.8 s), the longest first: it gets the long gap.
    clips = sorted(tf.corpus_clips(corpus), key=lambda c: -len(tf.read_wav(c[2])))[:5]
    rng = np.random.default_rng(7)
    gts, plans = {}, {}
    for k, (stem, npz, wav) in enumerate(clips):
        gt, audio = tf.load_clip(npz, wav)
        n = int(round(len(audio) / tf.RATE * 30))
        assert n > 60, (stem, n)
        plan = dict(lost=[5, 6, n // 2 + 3], nonfinite=[n // 3], jumps=[n // 4])
        if k == 0:  # one long gap of 0.5 s in the middle
            plan["gaps"] = [(n // 2 - 7, 15)]
            plan["lost"] = [5, 6]
        gts[stem], plans[stem] = (gt, audio), plan
        f = tf.track(gt, len(audio), rng=rng, **plan)
        for fmt in ("smirk", "emoca"):
            tf.save(os.path.join(tmp, f"trk_{fmt}", stem + ".npz"), f, fmt, with_fps=fmt == "smirk")
            tf.copy(wav, os.path.join(tmp, f"trk_{fmt}", stem + ".wav"))
    long_stem = clips[0][0]

    # --- SMIRK, long gaps split ---------------------------------------------------------
    out = os.path.join(tmp, "out_smirk")
    r = run("import", "--from", "smirk", "--layout", "flat", "--input",
            os.path.join(tmp, "trk_smirk"), "--output", out, "--quiet")
    assert "imported 5 of 5 tracker file(s): 6 clip(s)" in r.stdout, r.stdout
    report = json.load(open(os.path.join(out, "import.json")))
    by_name = {c["name"]: c for c in report["clips"]}
    for stem, (gt, audio) in gts.items():
        if stem == long_stem:
            continue
        check_clip(out, stem, gt, samples=len(audio), label="smirk ")
    src_report = {s["tracker"].split("/")[-1][:-4]: s for s in report["sources"]}
    assert src_report[clips[1][0]]["lost"] == 4, src_report[clips[1][0]]  # 3 flagged + 1 NaN
    assert src_report[clips[1][0]]["jumps"] == 1, src_report[clips[1][0]]
    assert src_report[long_stem]["long_gaps"] == 1, src_report[long_stem]
    gt, audio = gts[long_stem]
    n = int(round(len(audio) / tf.RATE * 30))
    first_gap, count = plans[long_stem]["gaps"][0]
    ranges = [(0, first_gap - 1), (first_gap + count, n - 1)]
    for part, (a, b) in enumerate(ranges, 1):
        name = f"{long_stem}_part{part}"
        assert name in by_name, (name, sorted(by_name))
        start = a / 30.0
        assert abs(by_name[name]["start_seconds"] - start) < 1e-9, by_name[name]
        s0 = int(round(start * tf.RATE))
        s1 = min(int(round((b + 1) / 30.0 * tf.RATE)), len(audio))
        check_clip(out, name, gt, start=start, samples=s1 - s0, label="split ")

    # The parts keep their RAVDESS fields: the protocol parses them (all actor 1: training).
    r = run("split", "--protocol", "ravdess", "--data", out, "--output", os.path.join(tmp, "sp"),
            "--set", "ravdess.validation_actor=2", "--set", "ravdess.test_actors=[3]")
    assert "train      6 clips" in r.stdout and "Actor_01:6" in r.stdout, r.stdout

    # --- SMIRK, long gaps drop -----------------------------------------------------------
    # (through --config: the config import.json recorded, with long_gap changed)
    config = dict(report["config"], long_gap="drop")
    with open(os.path.join(tmp, "drop.json"), "w") as f:
        json.dump(config, f)
    out_drop = os.path.join(tmp, "out_drop")
    r = run("import", "--from", "smirk", "--layout", "flat", "--input",
            os.path.join(tmp, "trk_smirk"), "--output", out_drop, "--config",
            os.path.join(tmp, "drop.json"), "--quiet")
    assert "imported 4 of 5 tracker file(s): 4 clip(s)" in r.stdout, r.stdout
    report = json.load(open(os.path.join(out_drop, "import.json")))
    assert [os.path.basename(s["file"]) for s in report["skipped"]] == [long_stem + ".npz"]
    assert "long_gap" in report["skipped"][0]["why"], report["skipped"]
    assert not any(f.startswith(long_stem) for f in os.listdir(out_drop))
    assert report["config"] == config, (report["config"], config)
    r = run("import", "--from", "smirk", "--layout", "flat", "--input",
            os.path.join(tmp, "trk_smirk"), "--output", os.path.join(tmp, "x"), "--set",
            "long_gap=sometimes", ok=False)
    assert r.returncode == 1 and "long_gap" in r.stderr and "sometimes" in r.stderr, r.stderr

    # --- neck relative to the median pose --------------------------------------------------
    out_rel = os.path.join(tmp, "out_rel")
    run("import", "--from", "smirk", "--layout", "flat", "--input",
        os.path.join(tmp, "trk_smirk"), "--output", out_rel, "--set",
        "neck_relative_to_median=true", "--quiet")
    stem = clips[1][0]
    raw = np.load(os.path.join(tmp, "trk_smirk", stem + ".npz"))
    ok = raw["valid"] & np.isfinite(raw["pose_params"]).all(1) & np.isfinite(
        raw["expression_params"]).all(1)
    ok[plans[stem]["jumps"]] = False
    rows = np.sort(raw["pose_params"][ok].astype(np.float64), 0)
    median = Rotation.from_rotvec(rows[(len(rows) - 1) // 2])
    z = np.load(os.path.join(out_rel, stem + ".npz"))
    gt, audio = gts[stem]
    want = tf.sample_gt(gt, np.arange(z["neck"].shape[0]) / 25.0)["neck"]
    want = (median.inv() * Rotation.from_rotvec(want)).as_rotvec()
    err = tf.angle_deg(z["neck"], want)
    print(f"  relative neck: mean {err.mean():.3f} max {err.max():.3f} deg")
    assert err.mean() < 0.3 and err.max() < 1.0, (err.mean(), err.max())

    # --- EMOCA: fps from --video-fps -------------------------------------------------------
    r = run("import", "--from", "emoca", "--layout", "flat", "--input",
            os.path.join(tmp, "trk_emoca"), "--output", os.path.join(tmp, "x"), "--strict",
            ok=False)
    assert r.returncode == 1 and "'fps'" in r.stderr and "--video-fps" in r.stderr, r.stderr
    assert not os.path.exists(os.path.join(tmp, "x"))
    out_e = os.path.join(tmp, "out_emoca")
    r = run("import", "--from", "emoca", "--layout", "flat", "--input",
            os.path.join(tmp, "trk_emoca"), "--output", out_e, "--video-fps", "30", "--quiet")
    assert "imported 5 of 5 tracker file(s): 6 clip(s)" in r.stdout, r.stdout
    for stem, (gt, audio) in gts.items():
        if stem != long_stem:
            check_clip(out_e, stem, gt, samples=len(audio), label="emoca ")
    print("roundtrip_test: ok")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
