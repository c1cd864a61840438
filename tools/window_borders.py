#!/usr/bin/env python3
"""How smoothly generated FLAME sequences cross the sliding-window borders.

  window_borders.py <pred folder> <ground-truth folder> [--window 32]

For every predicted .npz (and the ground truth of the same relative path) the
per-frame jump |p_t - p_{t-1}| of the face parameters (50 expression
coefficients and the jaw pitch, in radians x 10 to weigh it like a strong
coefficient) is split into jumps into a window's first frame (t = 32, 64, ...)
and all other jumps. Prints the ratio of their means for the prediction and
for the ground truth at the same frames: a model that stitches its windows
well has a ratio near the data's own.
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


def ratio(by_pos):
    inner = np.concatenate([np.asarray(j) for j in by_pos[1:]])
    return float(np.mean(by_pos[0]) / np.mean(inner)), len(by_pos[0])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("pred")
    ap.add_argument("gt")
    ap.add_argument("--window", type=int, default=32)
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
    print(json.dumps({"borders": n, "pred_border_to_inner_jump": r_pred,
                      "gt_border_to_inner_jump": r_gt, "pred_to_gt_jump_by_position": per_position}))


if __name__ == "__main__":
    main()
