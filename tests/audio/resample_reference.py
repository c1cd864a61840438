"""scipy.signal.resample_poly as the reference resampler.

usage: resample_reference.py <in.f32> <in_rate> <out_rate> <out.f64>
"""
import math
import sys

import numpy as np
from scipy.signal import resample_poly

x = np.fromfile(sys.argv[1], dtype=np.float32).astype(np.float64)
a, b = int(sys.argv[2]), int(sys.argv[3])
g = math.gcd(a, b)
y = resample_poly(x, b // g, a // g, window=("kaiser", 16.0))
y.astype(np.float64).tofile(sys.argv[4])
