"""Plots of the README's main job (scripts/demo.sh), through gnuplot:
head pitch and yaw over time of one held-out clip against the ground truth,
and the training loss. Needs numpy (/usr/bin/python3 on Debian) and gnuplot.

usage: demo_plots.py <run folder> <ground-truth .npz> <predicted .npz> <out folder>
"""
import json
import os
import subprocess
import sys

import numpy as np


def euler(axis_angle):
    """(T, 3) axis-angle -> (T, 2) pitch, yaw in degrees (R = Ry(yaw) Rx(pitch) Rz(roll))."""
    th = np.linalg.norm(axis_angle, axis=1, keepdims=True)
    k = axis_angle / np.maximum(th, 1e-12)
    kx, ky, kz = k[:, 0], k[:, 1], k[:, 2]
    c, s = np.cos(th[:, 0]), np.sin(th[:, 0])
    v = 1 - c
    r02 = kx * kz * v + ky * s
    r12 = ky * kz * v - kx * s
    r22 = c + kz * kz * v
    pitch = np.arcsin(np.clip(-r12, -1, 1))
    yaw = np.arctan2(r02, r22)
    return np.degrees(np.stack([pitch, yaw], 1))


run, gt_path, pred_path, out = sys.argv[1:5]
os.makedirs(out, exist_ok=True)
gt = euler(np.load(gt_path)["neck"].astype(np.float64))
pred = euler(np.load(pred_path)["neck"].astype(np.float64))
n = min(len(gt), len(pred))
head_tsv = os.path.join(out, "head_pose.tsv")
with open(head_tsv, "w") as f:
    f.write("# t_s gt_pitch gt_yaw pred_pitch pred_yaw (degrees)\n")
    for t in range(n):
        f.write(f"{t / 25:.3f}\t{gt[t, 0]:.4f}\t{gt[t, 1]:.4f}\t{pred[t, 0]:.4f}\t{pred[t, 1]:.4f}\n")
loss_tsv = os.path.join(out, "loss.tsv")
with open(loss_tsv, "w") as f:
    f.write("# step total base\n")
    for line in open(os.path.join(run, "log.jsonl")):
        r = json.loads(line)
        if r.get("type") == "train":
            f.write(f"{r['step']}\t{r['loss']['total']}\t{r['loss']['base']}\n")
clip = os.path.basename(gt_path)
script = f"""
set terminal pngcairo size 1000,600 font ",11"
set output '{os.path.join(out, "head_pose.png")}'
set multiplot layout 2,1 title 'Head rotation of {clip}: ground truth vs generated'
set ylabel 'pitch (deg)'
plot '{head_tsv}' using 1:2 with lines lw 2 title 'ground truth', '' using 1:4 with lines lw 2 title 'generated'
set xlabel 'time (s)'
set ylabel 'yaw (deg)'
plot '{head_tsv}' using 1:3 with lines lw 2 title 'ground truth', '' using 1:5 with lines lw 2 title 'generated'
unset multiplot
set output '{os.path.join(out, "loss.png")}'
set multiplot layout 1,1
set title 'Training loss (tiny configuration)'
set xlabel 'step'
set ylabel 'loss'
set logscale y
plot '{loss_tsv}' using 1:2 with lines lw 2 title 'total', '' using 1:3 with lines lw 2 title 'L_base'
unset multiplot
"""
subprocess.run(["gnuplot"], input=script, text=True, check=True)
print(os.path.join(out, "head_pose.png"))
print(os.path.join(out, "loss.png"))
