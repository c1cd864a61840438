#!/usr/bin/env python3
"""`ethead embed` as a user meets it, on the parity fixtures.

The fixture audio is written as 16 kHz float WAV (soundfile), so decoding is exact and the
features must match the references' hidden states (HF WavLMModel, official emotion2vec) to 1e-4.

  embed_cli_test.py /path/to/ethead
"""
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import soundfile as sf

FIX = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fixtures")


def check(cond, msg):
    if not cond:
        raise AssertionError(msg)


def main():
    ethead = sys.argv[1]
    tmp = tempfile.mkdtemp()

    def embed(*args):
        p = subprocess.run([ethead, "embed", *args], capture_output=True, text=True)
        return p.returncode, p.stdout + p.stderr

    try:
        w = np.load(os.path.join(FIX, "wavlm_layer_preln.npz"))
        e = np.load(os.path.join(FIX, "emotion2vec_tiny.npz"))
        os.makedirs(os.path.join(tmp, "in", "sub"))
        sf.write(os.path.join(tmp, "in", "a.wav"), w["audio"][0], 16000, subtype="FLOAT")
        sf.write(os.path.join(tmp, "in", "sub", "b.wav"), w["audio"][1], 16000, subtype="FLOAT")
        sf.write(os.path.join(tmp, "short.wav"), w["audio"][0][:300], 16000, subtype="FLOAT")
        wav_w = ["--model", "wavlm", "--weights", os.path.join(FIX, "wavlm_layer_preln.safetensors"),
                 "--device", "cpu"]

        # One file, default layer (HF last_hidden_state), 50 Hz frames.
        rc, out = embed(*wav_w, "--input", os.path.join(tmp, "in", "a.wav"),
                        "--output", os.path.join(tmp, "a.npz"))
        check(rc == 0, out)
        r = np.load(os.path.join(tmp, "a.npz"))
        check(np.abs(r["features"] - w["last_hidden_state"][0]).max() <= 1e-4, "wavlm last")
        check(float(r["frame_rate"]) == 50.0 and int(r["num_samples"]) == 20000, dict(r))
        n_frames = (20000 - 400) // 320 + 1
        check(r["features"].shape[0] == n_frames, r["features"].shape)

        # A folder, every layer, 25 fps: mirrored tree, round(duration * 25) frames.
        rc, out = embed(*wav_w, "--input", os.path.join(tmp, "in"), "--output",
                        os.path.join(tmp, "out"), "--layer", "all", "--fps", "25")
        check(rc == 0, out)
        r = np.load(os.path.join(tmp, "out", "sub", "b.npz"))
        hs = w["hidden_states"][:, 1]  # (layers + 1, T, C)
        check(r["features"].shape == (hs.shape[0], round(20000 / 16000 * 25), hs.shape[2]),
              r["features"].shape)
        # align_corners linear interpolation of the reference states, in numpy
        pos = np.arange(r["features"].shape[1]) * (hs.shape[1] - 1) / (r["features"].shape[1] - 1)
        lo = np.floor(pos).astype(int)
        hi = np.minimum(lo + 1, hs.shape[1] - 1)
        ref = hs[:, lo] * (1 - (pos - lo))[None, :, None] + hs[:, hi] * (pos - lo)[None, :, None]
        check(np.abs(r["features"] - ref).max() <= 1e-4, "wavlm all @25")
        check(float(r["frame_rate"]) == 25.0, r["frame_rate"])

        # emotion2vec: frame features and the utterance embedding.
        sf.write(os.path.join(tmp, "e.wav"), e["audio"][0], 16000, subtype="FLOAT")
        os.makedirs(os.path.join(tmp, "e"))  # an existing folder gets <stem>.npz
        rc, out = embed("--model", "emotion2vec", "--weights",
                        os.path.join(FIX, "emotion2vec_tiny.safetensors"), "--device", "cpu",
                        "--input", os.path.join(tmp, "e.wav"), "--output", os.path.join(tmp, "e"))
        check(rc == 0, out)
        r = np.load(os.path.join(tmp, "e", "e.npz"))
        check(np.abs(r["features"] - e["x"][0]).max() <= 1e-4, "e2v frames")
        check(np.abs(r["utterance"] - e["utterance"][0]).max() <= 1e-4, "e2v utterance")

        # Errors: too short audio names the file; a bad layer; the wrong model's weights.
        rc, out = embed(*wav_w, "--input", os.path.join(tmp, "short.wav"),
                        "--output", os.path.join(tmp, "s.npz"))
        check(rc == 1 and "short.wav" in out and "receptive field of 400" in out, out)
        rc, out = embed(*wav_w, "--layer", "9", "--input", os.path.join(tmp, "in"),
                        "--output", os.path.join(tmp, "x"))
        check(rc == 1 and "--layer 9 is out of range" in out, out)
        rc, out = embed("--model", "wavlm", "--weights",
                        os.path.join(FIX, "emotion2vec_tiny.safetensors"), "--input",
                        os.path.join(tmp, "e.wav"), "--output", os.path.join(tmp, "y.npz"))
        check(rc == 1 and "holds no WavLM weights" in out, out)
        print("ethead embed: all checks passed")
        return 0
    finally:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    sys.exit(main())
