#!/bin/sh
# cmake --install into a temporary prefix, build docs/examples against it with
# find_package(ethead), train a 2-step tiny model and generate one clip.
# usage: install_test.sh <build dir> <source dir> <python>
set -eu
build=$1; src=$2; py=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cmake --install "$build" --prefix "$tmp/prefix" > "$tmp/install.log"
# Versioned SONAMEs, the licence and the docs in the install tree.
lib=$(find "$tmp/prefix" -name 'libethead_pipeline.so' | head -n 1)
soname=$(objdump -p "$lib" | awk '/SONAME/ {print $2}')
mm=$(sed -n 's/^project(ethead VERSION \([0-9]*\.[0-9]*\)\..*/\1/p' "$src/CMakeLists.txt")
[ "$soname" = "libethead_pipeline.so.$mm" ] || { echo "install_test: SONAME '$soname', version $mm" >&2; exit 1; }
[ -f "$tmp/prefix/share/doc/ethead/LICENSE" ] && [ -f "$tmp/prefix/share/doc/ethead/docs/design.md" ] \
  || { echo "install_test: LICENSE or docs not installed" >&2; exit 1; }
cmake -S "$src/docs/examples" -B "$tmp/example" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DCMAKE_PREFIX_PATH="$tmp/prefix" > "$tmp/configure.log"
cmake --build "$tmp/example" > "$tmp/build.log"
# The inference API links the model layer, not the training code: neither
# the example's libraries (ldd lists them transitively) nor the installed
# ethead::pipeline target may name train, data or metrics.
if ldd "$tmp/example/generate" | grep -E 'libethead_(train|data|metrics)'; then
  echo "install_test: the inference example links training code" >&2
  exit 1
fi
ldd "$tmp/example/generate" | grep -q 'libethead_model' || {
  echo "install_test: the example does not link ethead::model" >&2
  exit 1
}
targets=$(find "$tmp/prefix" -name 'etheadTargets.cmake')
if sed -n '/set_target_properties(ethead::pipeline/,/^)/p' "$targets" |
    grep -E 'ethead::(train|data|metrics)'; then
  echo "install_test: ethead::pipeline's interface names training code" >&2
  exit 1
fi
"$py" "$src/tests/train/make_clips.py" "$tmp/data" 4 9 1.4 2.0
"$tmp/prefix/bin/ethead" train --config "$src/tests/common/tiny_run.json" --data "$tmp/data" \
    --output "$tmp/run" --quiet --set train.steps=2 --set train.batch=2 \
    > "$tmp/train.log" 2>&1
wav=$(find "$tmp/data" -name '*.wav' | sort | head -n 1)
"$tmp/example/generate" "$tmp/run" "$wav" "$tmp/out.npz"
"$py" - "$wav" "$tmp/out.npz" <<'PY'
import sys
import numpy as np
import soundfile as sf
x, sr = sf.read(sys.argv[1])
t = int(np.floor(len(x) / sr * 25 + 0.5))
out = np.load(sys.argv[2])
assert out["exp"].shape == (t, 50) and out["neck"].shape == (t, 3), (out["exp"].shape, t)
assert np.isfinite(out["exp"]).all()
PY
echo "install_test: ok"
