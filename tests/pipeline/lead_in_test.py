"""scripts/lead_in.py on a hand-made clip: the padded audio is K frames of zeros followed by the
original samples exactly, the shape file travels along, trimming a padded sequence gives back
the original arrays, and existing output folders and bad arguments are refused.

  lead_in_test.py <scripts/lead_in.py>
"""
import os
import subprocess
import sys
import tempfile
import wave

import numpy as np

tool = sys.argv[1]
RATE, K = 16000, 7


def run(*args, ok=True):
    p = subprocess.run([sys.executable, tool, *args], capture_output=True, text=True)
    assert (p.returncode == 0) == ok, (args, p.returncode, p.stdout, p.stderr)
    return p.stdout + p.stderr


with tempfile.TemporaryDirectory() as d:
    clips = os.path.join(d, "clips", "Actor_01")
    os.makedirs(clips)
    audio = (np.random.default_rng(0).normal(size=RATE) * 3000).astype("<i2")
    with wave.open(os.path.join(clips, "a.wav"), "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(RATE), w.writeframes(audio.tobytes())
    rng = np.random.default_rng(1)
    seq = {"exp": rng.normal(size=(25, 50)), "jaw": rng.normal(size=(25, 3)),
           "neck": rng.normal(size=(25, 3)), "shape": rng.normal(size=100), "fps": np.array(25.0)}
    np.savez(os.path.join(clips, "a.npz"), **seq)

    out = os.path.join(d, "padded")
    run("pad", os.path.join(d, "clips"), out, "--frames", str(K))
    with wave.open(os.path.join(out, "Actor_01", "a.wav")) as w:
        assert w.getframerate() == RATE and w.getnchannels() == 1
        padded = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")
    n = K * RATE // 25
    assert len(padded) == n + len(audio), len(padded)
    assert not padded[:n].any() and np.array_equal(padded[n:], audio)
    shape = np.load(os.path.join(out, "Actor_01", "a.npz"))["shape"]
    assert np.array_equal(shape, seq["shape"])

    # A generated sequence of the padded clip: K leading frames, then the original ones.
    gen = os.path.join(d, "gen", "Actor_01")
    os.makedirs(gen)
    long = {k: (np.concatenate([np.zeros((K,) + v.shape[1:]), v]) if k in ("exp", "jaw", "neck")
                else v) for k, v in seq.items()}
    np.savez(os.path.join(gen, "a.npz"), **long)
    back = os.path.join(d, "trimmed")
    run("trim", os.path.join(d, "gen"), back, "--frames", str(K))
    t = np.load(os.path.join(back, "Actor_01", "a.npz"))
    for k, v in seq.items():
        assert np.array_equal(t[k], v), k

    # Refusals: an existing output folder, no clips, a lead-in longer than the sequence.
    assert "already exists" in run("pad", os.path.join(d, "clips"), out, "--frames", "3", ok=False)
    assert "no .wav files" in run("pad", back, os.path.join(d, "x"), "--frames", "3", ok=False)
    assert "not more than" in run("trim", os.path.join(d, "gen"), os.path.join(d, "y"),
                                  "--frames", "40", ok=False)
    assert not os.path.exists(os.path.join(d, "y"))  # checked before anything is written
    assert "at least 1" in run("trim", os.path.join(d, "gen"), os.path.join(d, "z"),
                               "--frames", "0", ok=False)
    # Unreadable inputs are named, and nothing is written.
    bad = os.path.join(d, "bad")
    os.makedirs(bad)
    with open(os.path.join(bad, "b.wav"), "wb") as f:
        f.write(b"RIFF\x00\x00not a wave file")
    with open(os.path.join(bad, "b.npz"), "wb") as f:
        f.write(b"PK\x03\x04 not a zip archive")
    msg = run("pad", bad, os.path.join(d, "p"), "--frames", "3", ok=False)
    assert "b.wav" in msg and "not a readable WAV" in msg, msg
    msg = run("trim", bad, os.path.join(d, "t"), "--frames", "3", ok=False)
    assert "b.npz" in msg and "not a readable .npz" in msg, msg
    assert not os.path.exists(os.path.join(d, "p")) and not os.path.exists(os.path.join(d, "t"))
print("lead_in_test: ok")
