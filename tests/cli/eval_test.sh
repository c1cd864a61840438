#!/bin/sh
# ethead eval end to end on the synthetic FLAME model: two folders of RAVDESS-named
# sequences, the JSON and Markdown reports, and the errors for unmatched clips.
# usage: eval_cli_test.sh <ethead> <python>
set -eu
ethead=$1
python=$2
dir=$(mktemp -d /tmp/ethead_eval_cli.XXXXXX)
trap 'rm -rf "$dir"' EXIT
"$ethead" flame-synth --output "$dir/flame" > /dev/null
"$python" - "$dir" <<'PY'
import os, sys
import numpy as np
d = sys.argv[1]
rng = np.random.default_rng(0)
for side in ("gt", "pred"):
    os.makedirs(os.path.join(d, side))
for i, (emo, actor) in enumerate([(3, 23), (3, 24), (4, 23), (4, 24), (5, 23), (5, 24)]):
    name = "03-01-%02d-01-02-01-%02d" % (emo, actor)
    t = 60 + 10 * i
    tt = np.arange(t)[:, None]
    shape = rng.normal(size=100) * 0.5
    def seq(seed, frames):
        r = np.random.default_rng(seed)
        ft = np.arange(frames)[:, None]
        return dict(exp=(np.sin(0.2 * ft + r.normal(size=(1, 50))) + 0.1 * r.normal(size=(frames, 50))).astype(np.float32),
                    jaw=0.05 * np.abs(np.sin(0.3 * ft + r.normal(size=(1, 3)))) * [1, 0, 0],
                    neck=0.1 * np.sin((0.05 + 0.01 * (seed % 5)) * ft + r.normal(size=(1, 3))),
                    shape=shape, fps=np.array(25.0))
    np.savez(os.path.join(d, "gt", name + ".npz"), **seq(i, t))
    np.savez(os.path.join(d, "pred", name + ".npz"), **seq(100 + i, t + i % 2))
PY
"$ethead" eval --flame "$dir/flame/model.npz" --regions "$dir/flame/regions.npz" \
  --gt "$dir/gt" --pred "$dir/pred" --output "$dir/report.json" --markdown "$dir/report.md" \
  --per-emotion > "$dir/stdout.txt"
"$python" - "$dir" <<'PY'
import json, os, sys
d = sys.argv[1]
r = json.load(open(os.path.join(d, "report.json")))
a = r["all"]
assert a["sequences"] == 6, a
assert a["frames"] == sum(60 + 10 * i for i in range(6)), a
for k in ("lve", "eve", "fdd", "ba", "fid_k"):
    assert a[k] is not None and a[k] == a[k], (k, a[k])
assert a["lve"] > 0 and a["eve"] > 0 and a["fid_k"] > 0, a
assert sorted(r["per_emotion"]) == ["angry", "happy", "sad"], r["per_emotion"].keys()
md = open(os.path.join(d, "report.md")).read()
assert "LVE (×1e-5)" in md and "| happy | 2 |" in md, md
# Smoothness: both sides are drawn by the same rule (same noise), so the ratios are near 1.
for k in ("face", "head"):
    assert a[k + "_acc_gt"] > 0 and 0.5 < a[k + "_acc_ratio"] < 2, (k, a)
    assert abs(a[k + "_acc_ratio"] - a[k + "_acc_pred"] / a[k + "_acc_gt"]) < 1e-12, a
assert "face acc. ratio" in md, md
PY
# A clip without a prediction is an error naming it.
rm "$dir/pred/03-01-05-01-02-01-24.npz"
if "$ethead" eval --flame "$dir/flame/model.npz" --regions "$dir/flame/regions.npz" \
    --gt "$dir/gt" --pred "$dir/pred" --output "$dir/r2.json" 2> "$dir/err.txt"; then
  echo "expected a failure"; exit 1
fi
grep -q "no prediction for 03-01-05-01-02-01-24" "$dir/err.txt"
echo "eval_cli_test: ok"
