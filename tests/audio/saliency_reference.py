"""The appendix's saliency formula, written from the paper with numpy.

usage: saliency_reference.py <f0.f32> <patch> <stride> <freq_patches> <out_prefix> [mean std]
Writes <out_prefix>profile.f64 (frames,) and <out_prefix>patches.f64
(time_patches, freq_patches). Without mean/std the baseline is the log-F0
mean and (population) standard deviation of the utterance's voiced frames.
"""
import sys

import numpy as np

f0 = np.fromfile(sys.argv[1], dtype=np.float32).astype(np.float64)
patch, stride, freq_patches = map(int, sys.argv[2:5])
voiced = f0 > 0                       # non-silent voiced frames
log_f0 = np.log(f0[voiced])           # logarithmic transformation
if len(sys.argv) > 7:
    mean, std = float(sys.argv[6]), float(sys.argv[7])
else:
    mean, std = log_f0.mean(), log_f0.std()
profile = np.zeros_like(f0)
profile[voiced] = np.abs((log_f0 - mean) / std)   # |z-score|; 0 unvoiced
n = (len(f0) - patch) // stride + 1
scores = np.array([profile[p * stride:p * stride + patch].mean() for p in range(n)])
patches = np.repeat(scores[:, None], freq_patches, axis=1)  # broadcast along frequency
profile.tofile(sys.argv[5] + "profile.f64")
patches.astype(np.float64).tofile(sys.argv[5] + "patches.f64")
