#!/usr/bin/env python3
"""Paired differences of an `ethead ablate` table against one of its rows.

The seeds of a table are paired: seed s of every row trains with train.seed = s
(the data order, the initial weights and the sampling noise all start from it;
rows whose models differ in shape draw their weights differently). With few
seeds the spread between seeds (table.md's ± std) hides differences between
rows that every seed agrees on; the per-seed difference row − baseline shows
them. For each row and
metric this prints the mean of the differences as a share of the baseline's
mean, then the mean difference ± its sample std over the seeds, in the table's
display units. Standard library only.

usage: ablate_paired.py <ablation>/table.json [--baseline LABEL] (default "WavLM+emotion2vec",
       Table scaleup: "Baseline")
"""
import json
import math
import sys

KEYS = [("lve", "LVE"), ("eve", "EVE"), ("fdd", "FDD"), ("ba", "BA"), ("fid_k", "FID_k"),
        ("face_ratio", "face acc."), ("head_ratio", "head acc.")]


def main():
    args = sys.argv[1:]
    if not args or args[0] in ("-h", "--help"):
        sys.exit(__doc__)
    table = json.load(open(args[0]))
    rows = table["rows"]
    labels = [r["label"] for r in rows]
    baseline = args[args.index("--baseline") + 1] if "--baseline" in args else (
        "WavLM+emotion2vec" if "WavLM+emotion2vec" in labels else "Baseline")
    if baseline not in labels:
        sys.exit(f"{args[0]}: no row labelled {baseline!r} (rows: {', '.join(labels)})")
    base = rows[labels.index(baseline)]["metrics"]
    print(f"| Method − {baseline} (paired by seed) | " + " | ".join(n for _, n in KEYS) + " |")
    print("| --- |" + " ---: |" * len(KEYS))
    seen = {baseline}
    for r in rows:
        if r["label"] in seen:
            continue
        seen.add(r["label"])
        cells = []
        for k, _ in KEYS:
            a, b = r["metrics"][k]["values"], base[k]["values"]
            if len(a) != len(b):
                sys.exit(f"{args[0]}: row {r['label']!r} has {len(a)} seeds of {k}, "
                         f"the baseline {len(b)}")
            d = [x - y for x, y in zip(a, b)]
            m = sum(d) / len(d)
            s = math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1)) if len(d) > 1 else 0.0
            cells.append(f"{100 * m / (sum(b) / len(b)):+.1f}% ({m:+.3f} ± {s:.3f})")
        print(f"| {r['label']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
