"""Tiny fake datasets in the RAVDESS, MEAD and HDTF layouts through `ethead import`,
`ethead split --protocol ravdess|ood` and `ethead train` (docs/real-data.md). The tracker
files come from synthetic-corpus clips through tests/real/tracker_fakes.py, the audio from
the clips' WAVs as each dataset ships it:

- RAVDESS (Actor_XX/01-01-EE-II-SS-RR-AA): actor 1's audio is the track of its .mp4 videos,
  actor 2's the audio-only release (03-01-...wav) in another folder, actor 3's a WAV beside the
  tracker file; a song, a name that does not parse, a file in the wrong actor's folder and a
  video without an audio track are skipped with their reasons;
- MEAD (<subject>/video/<view>/<emotion>/level_<k>/<nnn>): audio from the separate audio tree
  as AAC .m4a (made by ffmpeg), decoded through a temporary file that is removed (TMPDIR is
  checked empty); another camera view is skipped;
- HDTF (WDA_<name>_<nnn>): WAVs in the --video folder; a non-HDTF name is skipped;
- the split counts equal the protocol's, computed here from the names (data/protocols.h's
  rules: in domain with validation actor 2 and test actor 3; out of domain with every 5th HDTF
  clip validating and MEAD testing), and the link trees hold exactly those clips;
- `ethead train` with tests/common/tiny_run.json runs on the out-of-domain train / val sets;
- bad inputs (wrong array names and shapes, fps missing, all frames lost, audio shorter than
  the video, a video without audio, a name that does not parse) are each an error naming the
  file with --strict, and nothing is written; without --strict they are listed skips;
- neither command replaces a folder it did not make, and both replace their own.

usage: layouts_test.py <ethead> <source dir> <corpus>
(<corpus>: `ethead synth --speakers 1 --sentences 2`, made by the real.corpus test)
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import tracker_fakes as tf  # noqa: E402

ethead, src, corpus = sys.argv[1], sys.argv[2], sys.argv[3]
tmp = tempfile.mkdtemp(prefix="ethead-layouts-")
tmpdir = os.path.join(tmp, "TMPDIR")
os.makedirs(tmpdir)
env = dict(os.environ, TMPDIR=tmpdir)


T0 = time.time()


def stage(name):
    print(f"  {time.time() - T0:5.1f} s  {name}", flush=True)


def run(*args, ok=True):
    r = subprocess.run([ethead, *args], capture_output=True, text=True, env=env)
    if ok and r.returncode != 0:
        sys.exit(f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout}{r.stderr}")
    return r


def p(*parts):
    return os.path.join(tmp, *parts)


def listing(folder):
    # .ethead-output: the marker of a folder ethead wrote (io/output_policy.h), checked by
    # the output-policy tests; here only the clips count.
    return sorted(f for f in os.listdir(folder) if f != ".ethead-output")


try:
    pool = tf.corpus_clips(corpus)
    rng = np.random.default_rng(3)
    take = iter(pool)

    def fake(tracker_path, fmt="smirk", **kw):
        """Tracker file from the next corpus clip; returns its wav path."""
        _, npz, wav = next(take)
        gt, audio = tf.load_clip(npz, wav)
        tf.save(tracker_path, tf.track(gt, len(audio), rng=rng, **kw), fmt)
        return wav

    # --- RAVDESS ---------------------------------------------------------------------------
    recordings = [(3, 1, 1), (3, 2, 1), (5, 1, 1), (5, 2, 2)]
    ravdess_names = []
    for actor in (1, 2, 3):
        for emo, st, rep in recordings:
            rest = f"01-{emo:02d}-01-{st:02d}-{rep:02d}-{actor:02d}"
            name = "01-" + rest
            wav = fake(p("trk_ravdess", f"Actor_{actor:02d}", name + ".npz"))
            if actor == 1:
                tf.make_video(p("RAVDESS", f"Actor_{actor:02d}", name + ".mp4"), wav)
            elif actor == 2:
                tf.copy(wav, p("RAVDESS", "Audio_Speech_Actors_01-24", f"Actor_{actor:02d}",
                               "03-" + rest + ".wav"))
            else:
                tf.copy(wav, p("trk_ravdess", f"Actor_{actor:02d}", name + ".wav"))
            ravdess_names.append(name)
    fake(p("trk_ravdess", "Actor_01", "01-02-03-01-01-01-01.npz"))  # a song
    fake(p("trk_ravdess", "Actor_01", "notes-01.npz"))  # not a RAVDESS name
    fake(p("trk_ravdess", "Actor_02", "01-01-08-01-01-01-01.npz"))  # actor 1 in Actor_02
    fake(p("trk_ravdess", "Actor_01", "01-01-04-01-01-01-01.npz"))
    tf.make_video(p("RAVDESS", "Actor_01", "01-01-04-01-01-01-01.mp4"), None, seconds=2)
    r = run("import", "--from", "smirk", "--layout", "ravdess", "--input", p("trk_ravdess"),
            "--video", p("RAVDESS"), "--output", p("clips", "ravdess"), "--quiet")
    assert "imported 12 of 16 tracker file(s): 12 clip(s)" in r.stdout, r.stdout
    rep = json.load(open(p("clips", "ravdess", "import.json")))
    why = {os.path.basename(s["file"]): s["why"] for s in rep["skipped"]}
    assert "song" in why["01-02-03-01-01-01-01.npz"], why
    assert "RAVDESS name" in why["notes-01.npz"], why
    assert "Actor_01" in why["01-01-08-01-01-01-01.npz"], why
    assert "no audio track" in why["01-01-04-01-01-01-01.npz"], why
    audio_of = {os.path.basename(s["tracker"])[:-4]: s["audio"] for s in rep["sources"]}
    assert audio_of["01-01-03-01-01-01-01"].endswith("Actor_01/01-01-03-01-01-01-01.mp4")
    assert audio_of["01-01-03-01-01-01-02"].endswith(
        "Audio_Speech_Actors_01-24/Actor_02/03-01-03-01-01-01-02.wav"), audio_of
    assert audio_of["01-01-03-01-01-01-03"].startswith(p("trk_ravdess")), audio_of
    assert listing(p("clips", "ravdess")) == sorted(
        [n + e for n in ravdess_names for e in (".npz", ".wav")] + ["import.json"])

    stage("ravdess")
    # --- MEAD ------------------------------------------------------------------------------
    mead = [("M003", "angry", 1, "001"), ("M003", "neutral", 1, "001"),
            ("W009", "happy", 2, "001")]
    for subject, emo, level, num in mead:
        wav = fake(p("trk_mead", subject, "video", "front", emo, f"level_{level}", num + ".npz"))
        tf.make_m4a(p("MEAD", subject, "audio", emo, f"level_{level}", num + ".m4a"), wav)
    fake(p("trk_mead", "M003", "video", "left_30", "angry", "level_1", "001.npz"))
    r = run("import", "--from", "smirk", "--layout", "mead", "--input", p("trk_mead"),
            "--video", p("MEAD"), "--output", p("clips", "mead"), "--quiet")
    assert "imported 3 of 4 tracker file(s): 3 clip(s)" in r.stdout, r.stdout
    mead_names = [f"{s}_front_{e}_level_{l}_{n}" for s, e, l, n in mead]
    assert listing(p("clips", "mead")) == sorted(
        [n + e for n in mead_names for e in (".npz", ".wav")] + ["import.json"])
    rep = json.load(open(p("clips", "mead", "import.json")))
    assert "left_30" in rep["skipped"][0]["why"], rep["skipped"]
    assert all(s["audio"].endswith(".m4a") for s in rep["sources"]), rep["sources"]
    assert os.listdir(tmpdir) == [], os.listdir(tmpdir)  # the decoded WAVs are gone
    for n in mead_names:
        z = np.load(p("clips", "mead", n + ".npz"))
        w = tf.read_wav(p("clips", "mead", n + ".wav"))
        assert z["exp"].shape[0] == round(len(w) / 16000 * 25), n

    stage("mead")
    # --- HDTF ------------------------------------------------------------------------------
    hdtf_names = [f"WDA_Person{k}_000" for k in range(5)]
    for n in hdtf_names:
        tf.copy(fake(p("trk_hdtf", n + ".npz")), p("HDTF", n + ".wav"))
    fake(p("trk_hdtf", "interview_clip.npz"))
    r = run("import", "--from", "smirk", "--layout", "hdtf", "--input", p("trk_hdtf"), "--video",
            p("HDTF"), "--output", p("clips", "hdtf"), "--quiet")
    assert "imported 5 of 6 tracker file(s): 5 clip(s)" in r.stdout, r.stdout

    stage("hdtf")
    # --- split: in domain ------------------------------------------------------------------
    def expect_ravdess(names, val_actor=2, test_actors=(3,)):
        sets = {"train": [], "val": [], "test": []}
        for n in names:
            st, actor = int(n.split("-")[4]), int(n.split("-")[6])
            held = actor == val_actor or actor in test_actors
            sets["train" if not held or st == 1 else "val" if actor == val_actor
                 else "test"].append(n)
        return sets

    sets_args = ["--set", "ravdess.validation_actor=2", "--set", "ravdess.test_actors=[3]"]
    r = run("split", "--protocol", "ravdess", "--data", p("clips", "ravdess"), "--output",
            p("splits", "ravdess"), *sets_args)
    want = expect_ravdess(ravdess_names)
    assert [len(want[s]) for s in ("train", "val", "test")] == [8, 2, 2], want
    for s in ("train", "val", "test"):
        assert f"{s:<5} {len(want[s]):6d} clips" in r.stdout, r.stdout
        got = listing(p("splits", "ravdess", s))
        assert got == sorted(n + e for n in want[s] for e in (".npz", ".wav")), (s, got)
        assert all(os.path.islink(p("splits", "ravdess", s, f)) for f in got)
        lines = open(p("splits", "ravdess", s + ".txt")).read().split()
        assert sorted(os.path.basename(x)[:-4] for x in lines) == sorted(want[s])
    assert "Actor_01:4 Actor_02:2 Actor_03:2" in r.stdout, r.stdout

    # --- split: out of domain --------------------------------------------------------------
    r = run("split", "--protocol", "ood", "--data", p("clips", "ravdess"), "--data",
            p("clips", "hdtf"), "--data", p("clips", "mead"), "--output", p("splits", "ood"),
            *sets_args, "--set", "hdtf_validation_every=5")
    hd = sorted(hdtf_names)
    want = {"train": want["train"] + want["test"] + [h for i, h in enumerate(hd) if i % 5 != 4],
            "val": want["val"] + [h for i, h in enumerate(hd) if i % 5 == 4],
            "test": mead_names}
    assert [len(want[s]) for s in ("train", "val", "test")] == [14, 3, 3], want
    for s in ("train", "val", "test"):
        got = listing(p("splits", "ood", s))
        assert got == sorted(n + e for n in want[s] for e in (".npz", ".wav")), (s, got)
    assert "M003:2 W009:1" in r.stdout and "HDTF:4" in r.stdout, r.stdout

    stage("split")
    # --- train on the result ---------------------------------------------------------------
    r = run("train", "--config", os.path.join(src, "tests/common/tiny_run.json"), "--data",
            p("splits", "ood", "train"), "--val", p("splits", "ood", "val"), "--output",
            p("run"), "--set", "train.steps=2", "--quiet")
    log = [json.loads(line) for line in open(p("run", "log.jsonl"))]
    assert any(rec.get("step") == 2 for rec in log), log[-1]

    stage("train")
    # --- the output folder policy ----------------------------------------------------------
    os.makedirs(p("foreign"))
    open(p("foreign", "notes.txt"), "w").write("mine")
    for cmd in (["import", "--from", "smirk", "--layout", "hdtf", "--input", p("trk_hdtf"),
                 "--video", p("HDTF")],
                ["split", "--protocol", "ravdess", "--data", p("clips", "ravdess"), *sets_args]):
        r = run(*cmd, "--output", p("foreign"), ok=False)
        assert r.returncode == 1 and "not made by" in r.stderr, r.stderr
        assert listing(p("foreign")) == ["notes.txt"]
    run("import", "--from", "smirk", "--layout", "hdtf", "--input", p("trk_hdtf"), "--video",
        p("HDTF"), "--output", p("clips", "hdtf"), "--quiet")  # its own: replaced
    run("split", "--protocol", "ravdess", "--data", p("clips", "ravdess"), "--output",
        p("splits", "ravdess"), *sets_args)
    open(p("clips", "hdtf", "extra.txt"), "w").write("mine")
    r = run("import", "--from", "smirk", "--layout", "hdtf", "--input", p("trk_hdtf"), "--video",
            p("HDTF"), "--output", p("clips", "hdtf"), ok=False)
    assert r.returncode == 1 and "extra.txt" in r.stderr, r.stderr

    stage("policy")
    # --- bad inputs --------------------------------------------------------------------------
    _, npz0, wav0 = pool[-1]
    gt0, audio0 = tf.load_clip(npz0, wav0)
    good = tf.track(gt0, len(audio0), rng=rng)
    n0 = good["exp"].shape[0]
    cases = {
        "wrong_name": (dict(expression_params=None, expression=good["exp"].astype(np.float32)),
                       {}, "no array 'expression_params'"),
        "wrong_shape": (dict(expression_params=good["exp"][:, :49].astype(np.float32)), {},
                        "must have shape (N, 50)"),
        "no_fps": (dict(fps=None), {}, "no array 'fps' and no --video-fps"),
        "all_lost": (dict(valid=np.zeros(n0, bool)), {}, f"all {n0} frames are lost"),
        "short_audio": ({}, dict(audio=audio0[: len(audio0) // 2]), "the audio lasts"),
    }
    for case, (override, extra, message) in cases.items():
        d = p("bad", case)
        tf.save(os.path.join(d, "clip.npz"), good, "smirk", **override)
        tf.write_wav(os.path.join(d, "clip.wav"), extra.get("audio", audio0))
    d = p("bad", "no_audio")
    tf.save(os.path.join(d, "clip.npz"), good, "smirk")
    tf.make_video(os.path.join(d, "clip.mp4"), None, seconds=2)
    cases["no_audio"] = ({}, {}, "clip.mp4' has no audio track")
    # --strict: an error naming the file, and nothing written (two of the cases; the
    # others are the same path with another message, checked as skips below).
    for case in ("all_lost", "no_audio"):
        r = run("import", "--from", "smirk", "--layout", "flat", "--input", p("bad", case),
                "--output", p("bad_out", case), "--strict", ok=False)
        assert r.returncode == 1, (case, r.stdout, r.stderr)
        assert p("bad", case, "clip.npz") in r.stderr and cases[case][2] in r.stderr, r.stderr
    r = run("import", "--from", "smirk", "--layout", "ravdess", "--input", p("bad", "wrong_name"),
            "--output", p("bad_out", "layout"), "--strict", ok=False)
    assert r.returncode == 1 and "clip.npz" in r.stderr and "RAVDESS name" in r.stderr, r.stderr
    assert os.listdir(p("bad_out")) == [], os.listdir(p("bad_out"))  # no folder, no leftovers
    # Without --strict: the good clip is imported, each bad one a listed skip.
    tf.save(p("bad", "good", "clip.npz"), good, "smirk")
    tf.write_wav(p("bad", "good", "clip.wav"), audio0)
    r = run("import", "--from", "smirk", "--layout", "flat", "--input", p("bad"), "--output",
            p("bad_mixed"), "--quiet")
    assert "imported 1 of 7 tracker file(s): 1 clip(s)" in r.stdout, r.stdout
    rep = json.load(open(p("bad_mixed", "import.json")))
    why = {os.path.basename(os.path.dirname(s["file"])): s["why"] for s in rep["skipped"]}
    assert sorted(why) == sorted(cases), rep["skipped"]
    for case, (_, _, message) in cases.items():
        assert p("bad", case, "clip.npz") in why[case] and message in why[case], (case, why[case])
    assert [c["name"] for c in rep["clips"]] == ["good_clip"], rep["clips"]
    assert os.listdir(tmpdir) == [], os.listdir(tmpdir)
    stage("bad inputs")
    print("layouts_test: ok")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
