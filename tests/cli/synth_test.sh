#!/bin/sh
# ethead synth end to end: two runs (two processes, different thread counts)
# with one seed give byte-identical folders, another seed does not, numpy
# reads what was written, and bad options are errors naming the option.
# usage: synth_test.sh <ethead> <python>
set -eu
ethead=$1
python=$2
dir=$(mktemp -d /tmp/ethead_synth_cli.XXXXXX)
trap 'rm -rf "$dir"' EXIT
"$ethead" synth --output "$dir/a" --speakers 1 --sentences 2 --seed 3 --threads 2 --quiet
"$ethead" synth --output "$dir/b" --speakers 1 --sentences 2 --seed 3 --threads 1 --quiet
diff -r "$dir/a" "$dir/b"
"$ethead" synth --output "$dir/c" --speakers 1 --sentences 2 --seed 4 --quiet
if cmp -s "$dir/a/Actor_01/03-01-05-02-01-01-01.npz" "$dir/c/Actor_01/03-01-05-02-01-01-01.npz"; then
  echo "seed 4 gave the same motion as seed 3"; exit 1
fi
"$python" - "$dir/a" <<'PY'
import json, sys
import numpy as np, soundfile as sf
d = sys.argv[1]
m = json.load(open(d + "/manifest.json"))
assert len(m["clips"]) == 60, len(m["clips"])
for c in m["clips"]:
    z = np.load(d + "/" + c["npz"])
    w, sr = sf.read(d + "/" + c["wav"])
    assert sr == 16000 and w.ndim == 1
    assert z["exp"].shape == (round(len(w) / sr * 25), 50), (c["name"], z["exp"].shape)
    assert z["jaw"].shape == z["neck"].shape == (z["exp"].shape[0], 3)
    assert z["shape"].shape == (100,) and float(z["fps"]) == 25.0
PY
if "$ethead" synth --output "$dir/d" --speakers 30 > "$dir/err" 2>&1; then
  echo "--speakers 30 was accepted"; exit 1
fi
grep -q "speakers: expected 1..24 (RAVDESS.s actor field), got 30" "$dir/err" || { cat "$dir/err"; exit 1; }
echo "synth_cli_test: ok"
