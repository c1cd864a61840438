"""Independent references for the metrics tests, written from the public
reference code's formulas (numpy + scipy):

  CodeTalker main/cal_metric.py           LVE (pooled), FDD
  Bailando utils/beat_align_score.py      beats (gaussian filter, argrelextrema), BA
  Bailando utils/metrics_new.py           normalize + calc_fid (scipy.linalg.sqrtm)
  aistplusplus_api features/kinetic.py    kinetic features (with the precedence quirk)
  (smoothness, not in any anchor: ethead's definition, docs/metrics.md)

Usage: reference.py <mode> <in.npz> <out.npz>
"""
import sys

import numpy as np
from scipy import linalg
from scipy.ndimage import gaussian_filter1d
from scipy.signal import argrelextrema
from scipy.spatial.transform import Rotation


def sequences(z, prefix):
    n = int(z["count"])
    return [z["%s%d" % (prefix, i)] for i in range(n)]


def mode_vertex(z):
    # CodeTalker: predictions cut to the GT length, frames of all sequences
    # pooled, per-frame max over region vertices of the squared L2 error.
    gts, preds, tmpls = sequences(z, "gt"), sequences(z, "pred"), sequences(z, "tmpl")
    lips, upper = z["lips"], z["upper"]
    gt_all, pred_all, diffs = [], [], []
    for gt, pred, tmpl in zip(gts, preds, tmpls):
        pred = pred[: gt.shape[0]]
        gt_all.extend(list(gt))
        pred_all.extend(list(pred))
        stds = []
        for x in (gt, pred):
            motion = x - tmpl[None]
            d = np.array([np.square(motion[:, v, :]) for v in upper])
            d = np.transpose(d, (1, 0, 2)).sum(axis=2)
            stds.append(np.mean(np.std(d, axis=0)))
        diffs.append(stds[0] - stds[1])
    gt_all, pred_all = np.array(gt_all), np.array(pred_all)

    def max_err(region):
        e = np.array([np.square(gt_all[:, v, :] - pred_all[:, v, :]) for v in region])
        e = np.transpose(e, (1, 0, 2)).sum(axis=2)
        return np.max(e, axis=1)

    return {
        "lve": np.mean(max_err(lips)),
        "eve": np.mean(max_err(upper)),
        "lip_frames": max_err(lips),
        "fdd_signed": sum(diffs) / len(diffs),
        "fdd_abs": np.mean(np.abs(diffs)),
        "d_diff": np.array(diffs),
    }


def beats_of(rot, sigma, truncate):
    r = Rotation.from_rotvec(rot) if rot.ndim == 2 else Rotation.from_matrix(rot)
    speed = (r[:-1].inv() * r[1:]).magnitude()
    smooth = gaussian_filter1d(speed, sigma, mode="reflect", truncate=truncate)
    return argrelextrema(smooth, np.less)[0], speed, smooth


def mode_ba(z):
    sigma, truncate = float(z["sigma"]), float(z["truncate"])
    out, scores = {}, []
    for i, (gt, pred) in enumerate(zip(sequences(z, "gt"), sequences(z, "pred"))):
        pred = pred[: gt.shape[0]]
        gb, speed, smooth = beats_of(gt, sigma, truncate)
        pb, _, _ = beats_of(pred, sigma, truncate)
        out["gt_beats%d" % i] = gb.astype(np.int64)
        out["pred_beats%d" % i] = pb.astype(np.int64)
        out["speed%d" % i] = speed
        out["smooth%d" % i] = smooth
        if len(gb) == 0 or len(pb) == 0:
            scores.append(np.nan)
            continue
        # Bailando's BA with the predicted beats as the averaged side.
        ba = 0.0
        for b in pb:
            ba += np.exp(-np.min((gb - b) ** 2) / 2 / 9)
        scores.append(ba / len(pb))
    scores = np.array(scores)
    out["scores"] = scores
    out["ba"] = np.mean(scores[~np.isnan(scores)]) if np.any(~np.isnan(scores)) else np.nan
    return out


def mode_gaussian(z):
    x = z["x"]
    return {"y": gaussian_filter1d(x, float(z["sigma"]), mode="reflect",
                                   truncate=float(z["truncate"]))}


# --- AIST++ kinetic features, from aist_plusplus/features/{kinetic,utils}.py ---

def avg_velocity_components(p, i, joint, window, ft, up, part):
    count = 0
    v = np.zeros(3)
    for j in range(-window, window + 1):
        if i + j - 1 < 0 or i + j >= len(p):
            continue
        v += p[i + j][joint] - p[i + j - 1][joint]
        count += 1
    if up == "y":
        comp = [v[0], v[2]] if part == "h" else [v[1]]
    else:
        comp = [v[0], v[1]] if part == "h" else [v[2]]
    return np.linalg.norm(np.array(comp) / (count * ft))


def avg_acceleration(p, i, joint, window, ft):
    count = 0
    a = np.zeros(3)
    for j in range(-window, window + 1):
        if i + j - 1 < 0 or i + j + 1 >= len(p):
            continue
        v2 = (p[i + j + 1][joint] - p[i + j][joint]) / ft
        v1 = p[i + j][joint] - p[i + j - 1][joint] / ft  # the original's precedence
        a += (v2 - v1) / ft
        count += 1
    return np.linalg.norm(a / count)


def kinetic(p, ft, window, up):
    feats = []
    for joint in range(p.shape[1]):
        h = sum(avg_velocity_components(p, i, joint, window, ft, up, "h") ** 2
                for i in range(1, len(p))) / (len(p) - 1.0)
        v = sum(avg_velocity_components(p, i, joint, window, ft, up, "v") ** 2
                for i in range(1, len(p))) / (len(p) - 1.0)
        e = sum(avg_acceleration(p, i, joint, window, ft)
                for i in range(1, len(p))) / (len(p) - 1.0)
        feats.extend([h, v, e])
    return np.array(feats, dtype=np.float32)


def mode_kinetic(z):
    ft, window = float(z["frame_time"]), int(z["window"])
    up = "y" if int(z["up"]) == 1 else "z"
    return {"f%d" % i: kinetic(p, ft, window, up) for i, p in enumerate(sequences(z, "p"))}


# --- Bailando normalize + calc_fid ---

def normalize(feat, feat2):
    mean = feat.mean(axis=0)
    std = feat.std(axis=0)
    return (feat - mean) / (std + 1e-10), (feat2 - mean) / (std + 1e-10)


def calc_fid(kps_gen, kps_gt):
    mu1, mu2 = np.mean(kps_gen, axis=0), np.mean(kps_gt, axis=0)
    sigma1, sigma2 = np.cov(kps_gen, rowvar=False), np.cov(kps_gt, rowvar=False)
    diff = mu1 - mu2
    eps = 1e-5
    covmean, _ = linalg.sqrtm(sigma1.dot(sigma2), disp=False)
    if not np.isfinite(covmean).all():
        offset = np.eye(sigma1.shape[0]) * eps
        covmean = linalg.sqrtm((sigma1 + offset).dot(sigma2 + offset))
    covmean = np.real(covmean)
    return diff.dot(diff) + np.trace(sigma1) + np.trace(sigma2) - 2 * np.trace(covmean)


def mode_fid(z):
    gt, pred = normalize(z["gt"], z["pred"])
    return {"fid": np.array(calc_fid(pred, gt))}


def mode_fid_pipeline(z):
    # From joint trajectories: kinetic features per sequence, then FID.
    ft, window = float(z["frame_time"]), int(z["window"])
    up = "y" if int(z["up"]) == 1 else "z"
    gts, preds = sequences(z, "gt"), sequences(z, "pred")
    fg = np.stack([kinetic(g, ft, window, up) for g in gts])
    fp = np.stack([kinetic(p[: g.shape[0]], ft, window, up) for g, p in zip(gts, preds)])
    gt, pred = normalize(fg, fp)
    return {"fid": np.array(calc_fid(pred, gt))}


def mode_sqrtm(z):
    s = linalg.sqrtm(z["s1"].dot(z["s2"]))
    return {"root": np.real(s), "trace": np.array(np.trace(np.real(s)))}


def mode_smoothness(z):
    # Mean over frame triples and points of |x[t+2] - 2 x[t+1] + x[t]|, pooled
    # over the sequences (predictions cut to the GT length), prediction over
    # ground truth; rotations as scipy matrices whose rows are the points.
    def acc(x):
        a = x[2:] - 2 * x[1:-1] + x[:-2]
        n = np.linalg.norm(a.reshape(a.shape[0], -1, 3), axis=-1)
        return n.sum(), n.size

    out = {}
    for key, conv in (("vert", lambda x: x),
                      ("rot", lambda r: Rotation.from_rotvec(r).as_matrix())):
        sums = {"gt": [0.0, 0], "pred": [0.0, 0]}
        for g, p in zip(sequences(z, key + "_gt"), sequences(z, key + "_pred")):
            for side, x in (("gt", g), ("pred", p[: g.shape[0]])):
                s, n = acc(conv(x))
                sums[side][0] += s
                sums[side][1] += n
        gt, pred = sums["gt"][0] / sums["gt"][1], sums["pred"][0] / sums["pred"][1]
        out[key + "_gt"], out[key + "_pred"], out[key + "_ratio"] = gt, pred, pred / gt
    return out


MODES = {"vertex": mode_vertex, "ba": mode_ba, "gaussian": mode_gaussian,
         "kinetic": mode_kinetic, "fid": mode_fid, "fid_pipeline": mode_fid_pipeline,
         "sqrtm": mode_sqrtm, "smoothness": mode_smoothness}

if __name__ == "__main__":
    mode, src, dst = sys.argv[1:4]
    z = np.load(src)
    out = MODES[mode](z)
    np.savez(dst, **{k: np.asarray(v) for k, v in out.items()})
