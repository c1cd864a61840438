#!/usr/bin/env python3
"""How smoothly generated FLAME sequences cross the sliding-window borders.

  window_borders.py <pred folder> <ground-truth folder> [--window 32] [--onset]

For every predicted .npz (and the ground truth of the same relative path) the
per-frame jump |p_t - p_{t-1}| of the face parameters (50 expression
coefficients and the jaw pitch, in radians x 10 to weigh it like a strong
coefficient) is split into jumps into a window's first frame (t = 32, 64, ...)
and all other jumps. Prints the ratio of their means for the prediction and
for the ground truth at the same frames: a model that stitches its windows
well has a ratio near the data's own.

It also splits the acceleration (second difference, centred on frame t) of
the face parameters and of the head rotation matrices (`neck`, axis-angle,
turned into matrices by Rodrigues' formula) by window position t mod 32,
prediction over ground truth: the positions 31 and 0 are the accelerations
whose three frames straddle a border. `*_acc_border` is their mean over the
mean at the other positions (1 = the border adds no jitter), `*_acc_ratio`
the prediction's mean over the ground truth's at every position (the
evaluator's face / head acceleration ratios, on parameters here).
"""
import argparse
import glob
import json
import os

import numpy as np


def jumps(files, window):
    """Per-frame jumps grouped by the position (t mod window) of the frame jumped into."""
    by_pos = [[] for _ in range(window)]
    for f in files:
        d = np.load(f)
        p = np.concatenate([d["exp"], 10.0 * d["jaw"][:, :1]], 1)
        jump = np.linalg.norm(np.diff(p, axis=0), axis=1)  # jump[t - 1]: into frame t
        for t in range(1, len(p)):
            by_pos[t % window].append(jump[t - 1])
    return by_pos


def rotation_matrices(aa):
    """Rodrigues: axis-angle (T, 3) -> rotation matrices (T, 3, 3)."""
    angle = np.linalg.norm(aa, axis=1)[:, None, None]
    axis = aa / np.maximum(angle[:, :, 0], 1e-12)
    k = np.zeros((len(aa), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(0, 2, 1)
    return np.eye(3)[None] + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def accelerations(files, window, head):
    """Acceleration magnitudes grouped by the window position of their centre frame."""
    by_pos = [[] for _ in range(window)]
    for f in files:
        d = np.load(f)
        if head:
            x = rotation_matrices(d["neck"].astype(np.float64)).reshape(len(d["neck"]), 3, 3)
            acc = np.linalg.norm(x[2:] - 2 * x[1:-1] + x[:-2], axis=2).sum(1)
        else:
            x = np.concatenate([d["exp"], 10.0 * d["jaw"][:, :1]], 1).astype(np.float64)
            acc = np.linalg.norm(x[2:] - 2 * x[1:-1] + x[:-2], axis=1)
        for t in range(1, len(x) - 1):
            by_pos[t % window].append(acc[t - 1])
    return by_pos


def speech_onset(wav_path):
    """The first 25 fps frame whose RMS reaches a tenth of the clip's loudest frame."""
    import wave
    with wave.open(wav_path) as w:
        if w.getsampwidth() != 2 or w.getnchannels() != 1:
            raise SystemExit(f"window_borders: {wav_path}: expected 16-bit mono PCM")
        hop = w.getframerate() // 25
        a = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float64)
    n = len(a) // hop
    if n == 0:
        raise SystemExit(f"window_borders: {wav_path}: shorter than a frame")
    rms = np.sqrt((a[: n * hop].reshape(n, hop) ** 2).mean(1))
    return int(np.argmax(rms >= 0.1 * rms.max()))


def onset_summary(pred, gt, window, head, lo=-4, hi=12):
    """Acceleration ratios by offset of the centre frame from the speech onset."""
    sums = {}
    away = [0.0, 0.0]
    for p, g in zip(pred, gt):
        wav = g[: -len(".npz")] + ".wav"
        if not os.path.exists(wav):
            raise SystemExit(f"window_borders: --onset needs {wav}")
        onset = speech_onset(wav)
        a_p, a_g = (accelerations([f], 1, head)[0] for f in (p, g))
        for i in range(min(len(a_p), len(a_g))):
            c = i + 1  # the centre frame
            k = c - onset
            s = sums.setdefault(k, [0.0, 0.0])
            s[0] += a_p[i]
            s[1] += a_g[i]
            if not (-2 <= k <= 6) and c % window not in (0, window - 1):
                away[0] += a_p[i]
                away[1] += a_g[i]
    return {
        "acc_by_onset_offset": {k: round(sums[k][0] / sums[k][1], 3)
                                for k in range(lo, hi + 1) if k in sums and sums[k][1] > 0},
        "acc_away_from_onset": away[0] / away[1] if away[1] > 0 else None,
    }


def acc_summary(pred, gt, window, head):
    p, g = accelerations(pred, window, head), accelerations(gt, window, head)
    by_position = [float(np.mean(a) / np.mean(b)) for a, b in zip(p, g)]
    border = [0, window - 1]
    inner = [i for i in range(window) if i not in border]
    return {
        "acc_ratio": float(np.mean(np.concatenate(p)) / np.mean(np.concatenate(g))),
        "acc_border": float(np.mean([by_position[i] for i in border])
                            / np.mean([by_position[i] for i in inner])),
        "acc_by_position": [round(r, 3) for r in by_position],
    }


def ratio(by_pos):
    inner = np.concatenate([np.asarray(j) for j in by_pos[1:]])
    return float(np.mean(by_pos[0]) / np.mean(inner)), len(by_pos[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("pred")
    ap.add_argument("gt")
    ap.add_argument("--window", type=int, default=32)
    ap.add_argument("--onset", action="store_true",
                    help="also split the accelerations by the offset from the speech onset")
    a = ap.parse_args()
    pred = sorted(glob.glob(os.path.join(a.pred, "**", "*.npz"), recursive=True))
    if not pred:
        raise SystemExit(f"window_borders: no .npz under {a.pred}")
    gt = [os.path.join(a.gt, os.path.relpath(p, a.pred)) for p in pred]
    j_pred, j_gt = jumps(pred, a.window), jumps(gt, a.window)
    r_pred, n = ratio(j_pred)
    r_gt, _ = ratio(j_gt)
    # Mean jump into each window position, prediction over ground truth (position 0: the border).
    per_position = [round(float(np.mean(p) / np.mean(g)), 3) for p, g in zip(j_pred, j_gt)]
    out = {"borders": n, "pred_border_to_inner_jump": r_pred,
           "gt_border_to_inner_jump": r_gt, "pred_to_gt_jump_by_position": per_position}
    for part, head in (("face", False), ("head", True)):
        for k, v in acc_summary(pred, gt, a.window, head).items():
            out[f"{part}_{k}"] = v
        if a.onset:
            for k, v in onset_summary(pred, gt, a.window, head).items():
                out[f"{part}_{k}"] = v
    print(json.dumps(out))


if __name__ == "__main__":
    main()
