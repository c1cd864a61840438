"""scripts/window_borders.py on hand-made sequences whose answers are known.

  window_borders_test.py <scripts/window_borders.py>

Ground truth: smooth sinusoids. Prediction: the ground truth with every
window's face parameters shifted by a constant (a step at each border, no
change inside a window) and one head frame at a border turned by 0.05 rad.
Then the face's accelerations equal the data's at every position but the two
that straddle a border, and the head's everywhere but the three centred next
to the turned frame. Rodrigues' formula is checked against scipy.
"""
import json
import os
import subprocess
import sys
import tempfile
import wave

import numpy as np
from scipy.spatial.transform import Rotation

tool = sys.argv[1]
sys.path.insert(0, os.path.dirname(tool))
import window_borders  # noqa: E402

aa = np.random.default_rng(1).normal(size=(50, 3))
assert np.abs(window_borders.rotation_matrices(aa) - Rotation.from_rotvec(aa).as_matrix()).max() < 1e-12

T, W, ONSET = 96, 32, 10
t = np.arange(T)[:, None]
with tempfile.TemporaryDirectory() as d:
    for side in ("gt", "pred"):
        os.makedirs(os.path.join(d, side, "A"))
    for i in range(3):
        exp = np.sin(0.1 * t + np.arange(50) / 7 + i).astype(np.float32)
        jaw = 0.1 * np.abs(np.sin(0.2 * t + i)) * np.array([[1.0, 0, 0]])
        neck = 0.1 * np.sin(0.07 * t + np.array([[0.0, 1.0, 2.0]]) + i)
        np.savez(os.path.join(d, "gt", "A", f"c{i}.npz"), exp=exp, jaw=jaw, neck=neck)
        tone = (8000 * np.sin(np.arange(T * 640) * 0.05)).astype("<i2")
        tone[: ONSET * 640] = 0
        with wave.open(os.path.join(d, "gt", "A", f"c{i}.wav"), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(16000)
            w.writeframes(tone.tobytes())
        step = (t // W).astype(np.float32) * 0.3
        neck_p = neck.copy()
        turned = Rotation.from_rotvec([0.05, 0, 0]) * Rotation.from_rotvec(neck[W])
        neck_p[W] = turned.as_rotvec()
        neck_p[ONSET] = (Rotation.from_rotvec([0.0, 0.05, 0]) * Rotation.from_rotvec(neck[ONSET])).as_rotvec()
        np.savez(os.path.join(d, "pred", "A", f"c{i}.npz"), exp=exp + step, jaw=jaw, neck=neck_p)
    out = subprocess.run([sys.executable, tool, os.path.join(d, "pred"), os.path.join(d, "gt"), "--onset"],
                         check=True, capture_output=True, text=True).stdout
r = json.loads(out)
face, head = r["face_acc_by_position"], r["head_acc_by_position"]
assert len(face) == W and len(head) == W, r
for pos in range(W):
    if pos in (0, W - 1):
        assert face[pos] > 1.5, (pos, face)
    else:
        assert abs(face[pos] - 1) < 1e-3, (pos, face)
    if pos in (W - 1, 0, 1, ONSET - 1, ONSET, ONSET + 1):
        assert head[pos] > 1.05, (pos, head)
    else:
        assert abs(head[pos] - 1) < 1e-3, (pos, head)
assert r["face_acc_border"] > 1.5 and r["face_acc_ratio"] > 1, r
assert r["head_acc_border"] > 1.02, r
assert r["pred_border_to_inner_jump"] > r["gt_border_to_inner_jump"], r
by_offset = r["head_acc_by_onset_offset"]
assert all(by_offset[str(k)] > 1.05 for k in (-1, 0, 1)), by_offset
assert all(abs(by_offset[str(k)] - 1) < 1e-3 for k in (-4, -3, -2, 2, 3, 4, 5, 6)), by_offset
assert r["head_acc_away_from_onset"] < min(by_offset[str(k)] for k in (-1, 0, 1)), r
assert abs(r["face_acc_by_onset_offset"]["0"] - 1) < 1e-3, r  # the face has no step at the onset
print("window_borders_test: ok")
