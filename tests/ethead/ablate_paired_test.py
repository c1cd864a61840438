"""scripts/ablate_paired.py on a hand-made table.json: the paired differences it
prints against the hand-computed ones, the repeated row printed once, and the
errors (no such baseline, unequal seed counts).

usage: ablate_paired_test.py <scripts/ablate_paired.py>
"""
import json
import os
import subprocess
import sys
import tempfile

tool = sys.argv[1]
KEYS = ["lve", "eve", "fdd", "ba", "fid_k", "face_ratio", "head_ratio"]


def row(label, lve, rest=1.0):
    m = {k: {"values": [rest, rest, rest]} for k in KEYS}
    m["lve"] = {"values": lve}
    return {"label": label, "metrics": m}


def run(table, *extra):
    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "table.json")
        with open(p, "w") as f:
            json.dump({"rows": table}, f)
        r = subprocess.run([sys.executable, tool, p, *extra], capture_output=True, text=True)
        return r.returncode, r.stdout + r.stderr


base = row("WavLM+emotion2vec", [4.0, 5.0, 6.0])
full = row("Ours full", [3.5, 4.6, 5.3])  # differences -0.5, -0.4, -0.7: mean -0.5333, std 0.1528
rc, out = run([base, full, row("Ours full", [9, 9, 9])])
assert rc == 0, out
lines = [l for l in out.splitlines() if l.startswith("| Ours full")]
assert len(lines) == 1, out  # a row the table repeats (ab1's three sections) is printed once
cells = [c.strip() for c in lines[0].strip("|").split("|")]
assert cells[1] == "-10.7% (-0.533 ± 0.153)", cells  # -0.5333 / mean(4, 5, 6) = -10.67%
assert all(c == "+0.0% (+0.000 ± 0.000)" for c in cells[2:]), cells
rc, out = run([row("Baseline", [1, 1, 1]), row("Small set", [2, 2, 2])])
assert rc == 0 and "| Small set | +100.0% (+1.000 ± 0.000)" in out, out
rc, out = run([base, full], "--baseline", "nothing")
assert rc != 0 and "no row labelled 'nothing'" in out, out
short = row("Ours full", [3.5, 4.6])
rc, out = run([base, short])
assert rc != 0 and "has 2 seeds of lve, the baseline 3" in out, out
print("ablate_paired_test: ok")
