"""Independent references for flame/motion_filters.h, from scipy:
savgol_filter (mode "interp"), np.interp, scipy.spatial.transform's Slerp and
Rotation (log / exp maps, relative rotations, angles).

usage: filters_reference.py <in.npz> <out.npz>
in:  per case <c>: <c>_x (T, C), <c>_aa (T, 3), <c>_positions (M,), <c>_window, <c>_order
out: per case <c>_ + savgol (T, C), interp (M, C), slerp (M, 3), smooth_rot (T, 3),
     step_angles (T,), relative (T, 3) = aa[0]^-1 aa[t]
"""
import sys

import numpy as np
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation, Slerp

z = np.load(sys.argv[1])
out = {}
for case in sorted({k.split("_", 1)[0] for k in z.files}):
    g = lambda k: z[f"{case}_{k}"]
    x, aa, pos = g("x"), g("aa"), g("positions")
    window, order = int(g("window")), int(g("order"))
    r = {"savgol": savgol_filter(x, window, order, axis=0, mode="interp")}
    n = x.shape[0]
    p = np.clip(pos, 0, n - 1)
    r["interp"] = np.stack([np.interp(p, np.arange(n), x[:, c]) for c in range(x.shape[1])], 1)
    rots = Rotation.from_rotvec(aa)
    r["slerp"] = Slerp(np.arange(len(aa)), rots)(np.clip(pos, 0, len(aa) - 1)).as_rotvec()
    # The mean as motion_filters.h defines it: the normalised sum of the unit
    # quaternions on the first one's hemisphere (scipy's quaternions are x, y, z, w).
    q = rots.as_quat()
    q = q * np.sign(q @ q[0])[:, None]
    mean = Rotation.from_quat(q.sum(0) / np.linalg.norm(q.sum(0)))
    tangent = (mean.inv() * rots).as_rotvec()
    r["smooth_rot"] = (mean * Rotation.from_rotvec(
        savgol_filter(tangent, window, order, axis=0, mode="interp"))).as_rotvec()
    steps = np.zeros(len(aa))
    steps[1:] = (rots[:-1].inv() * rots[1:]).magnitude()
    r["step_angles"] = steps
    r["relative"] = (rots[0].inv() * rots).as_rotvec()
    out.update({f"{case}_{k}": v for k, v in r.items()})
np.savez(sys.argv[2], **out)
