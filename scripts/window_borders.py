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


def rotation_matrices(aa):
    """Rodrigues: axis-angle (T, 3) -> rotation matrices (T, 3, 3)."""
    angle = np.linalg.norm(aa, axis=1)[:, None, None]
    axis = aa / np.maximum(angle[:, :, 0], 1e-12)
    k = np.zeros((len(aa), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -axis[:, 2], axis[:, 1], -axis[:, 0]
    k = k - k.transpose(0, 2, 1)
    return np.eye(3)[None] + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def load(path):
    """The face parameters (50 expression coefficients and the jaw pitch x 10) and the head
    rotation matrices of one sequence file, float64."""
    d = np.load(path)
    face = np.concatenate([d["exp"], 10.0 * d["jaw"][:, :1]], 1).astype(np.float64)
    return {"face": face, "head": rotation_matrices(d["neck"].astype(np.float64))}


def acceleration(x):
    """|x[t+1] - 2 x[t] + x[t-1]| for the centre frames t = 1 .. T-2: x (T, D), or rotation
    matrices (T, 3, 3) whose three rows' norms are summed."""
    a = x[2:] - 2 * x[1:-1] + x[:-2]
    return np.linalg.norm(a, axis=1) if a.ndim == 2 else np.linalg.norm(a, axis=2).sum(1)


def by_position(series, window):
    """Values s[t - 1] of each series grouped by the window position t mod window: a jump into
    frame t, or an acceleration centred on frame t."""
    groups = [[] for _ in range(window)]
    for s in series:
        for t in range(1, len(s) + 1):
            groups[t % window].append(s[t - 1])
    return groups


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


def onset_summary(acc_pred, acc_gt, onsets, window, lo=-4, hi=12):
    """Acceleration ratios by offset of the centre frame from the speech onset."""
    sums = {}
    away = [0.0, 0.0]
    for a_p, a_g, onset in zip(acc_pred, acc_gt, onsets):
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


def acc_summary(acc_pred, acc_gt, window):
    p, g = by_position(acc_pred, window), by_position(acc_gt, window)
    ratios = [float(np.mean(a) / np.mean(b)) for a, b in zip(p, g)]
    border = [0, window - 1]
    inner = [i for i in range(window) if i not in border]
    return {
        "acc_ratio": float(np.mean(np.concatenate(p)) / np.mean(np.concatenate(g))),
        "acc_border": float(np.mean([ratios[i] for i in border])
                            / np.mean([ratios[i] for i in inner])),
        "acc_by_position": [round(r, 3) for r in ratios],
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
    onsets = []
    if a.onset:
        for g in gt:
            wav = g[: -len(".npz")] + ".wav"
            if not os.path.exists(wav):
                raise SystemExit(f"window_borders: --onset needs {wav}")
            onsets.append(speech_onset(wav))
    d_pred, d_gt = [load(f) for f in pred], [load(f) for f in gt]
    j_pred, j_gt = (by_position([np.linalg.norm(np.diff(d["face"], axis=0), axis=1) for d in ds],
                                a.window) for ds in (d_pred, d_gt))
    r_pred, n = ratio(j_pred)
    r_gt, _ = ratio(j_gt)
    # Mean jump into each window position, prediction over ground truth (position 0: the border).
    per_position = [round(float(np.mean(p) / np.mean(g)), 3) for p, g in zip(j_pred, j_gt)]
    out = {"borders": n, "pred_border_to_inner_jump": r_pred,
           "gt_border_to_inner_jump": r_gt, "pred_to_gt_jump_by_position": per_position}
    for part in ("face", "head"):
        acc_pred = [acceleration(d[part]) for d in d_pred]
        acc_gt = [acceleration(d[part]) for d in d_gt]
        for k, v in acc_summary(acc_pred, acc_gt, a.window).items():
            out[f"{part}_{k}"] = v
        if a.onset:
            for k, v in onset_summary(acc_pred, acc_gt, onsets, a.window).items():
                out[f"{part}_{k}"] = v
    print(json.dumps(out))


if __name__ == "__main__":
    main()
