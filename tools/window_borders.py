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


def ratio(files, window):
    border, inner = [], []
    for f in files:
        d = np.load(f)
        p = np.concatenate([d["exp"], 10.0 * d["jaw"][:, :1]], 1)
        jump = np.linalg.norm(np.diff(p, axis=0), axis=1)  # jump[t - 1]: into frame t
        for t in range(1, len(p)):
            (border if t % window == 0 else inner).append(jump[t - 1])
    return float(np.mean(border) / np.mean(inner)), len(border)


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
    r_pred, n = ratio(pred, a.window)
    r_gt, _ = ratio(gt, a.window)
    print(json.dumps({"borders": n, "pred_border_to_inner_jump": r_pred,
                      "gt_border_to_inner_jump": r_gt}))


if __name__ == "__main__":
    main()
