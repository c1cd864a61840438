"""scipy.signal.resample_poly as the reference resampler.

usage: resample_reference.py <out_rate> <in.f32>:<in_rate>:<out.f64> ...
"""
import math
import sys

import numpy as np
from scipy.signal import resample_poly

out_rate = int(sys.argv[1])
for job in sys.argv[2:]:
    src, rate, dst = job.split(":")
    x = np.fromfile(src, dtype=np.float32).astype(np.float64)
    g = math.gcd(int(rate), out_rate)
    y = resample_poly(x, out_rate // g, int(rate) // g, window=("kaiser", 16.0))
    y.astype(np.float64).tofile(dst)
