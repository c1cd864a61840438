#!/usr/bin/env bash
# ethead stream as a user meets it: raw PCM on standard input, frames on
# standard output. Checks the record formats (jsonl, npy), the frame count,
# that chunk sizes of 1 sample, 10 ms, 333 ms and the whole input give the
# same bytes, that a context and look-ahead of the whole utterance give
# `ethead infer`'s frames exactly, resampling of --rate, and bad input: a
# stream that stops mid-sample, rates out of range, a reader that closes the
# pipe, empty input.
# usage: stream_cli_test.sh <ethead> <source dir> <python>
set -euo pipefail
ethead=$1; src=$2; py=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "stream_cli_test: FAILED: $*"; exit 1; }
"$py" "$src/tests/train/make_clips.py" "$tmp/data" 4 11 1.2 2.0
"$ethead" train --config "$src/tests/common/tiny_run.json" --data "$tmp/data" \
    --output "$tmp/run" --quiet --set train.steps=2 --set train.batch=2 \
    > "$tmp/train.log" 2>&1 || { cat "$tmp/train.log"; fail "training"; }

# 5.3 s of a voiced tone: as int16 PCM, a 16 kHz WAV of the same samples, and at 8 kHz.
"$py" - "$tmp" <<'PY'
import sys, wave
import numpy as np
out = sys.argv[1]
def tone(rate, seconds):
    t = np.arange(int(round(seconds * rate))) / rate
    f0 = 140 + 40 * np.sin(2 * np.pi * 0.8 * t)
    x = 0.3 * np.sin(2 * np.pi * np.cumsum(f0) / rate) * (0.55 + 0.45 * np.sin(2 * np.pi * 2.5 * t))
    return np.round(x * 32767).astype("<i2")
x = tone(16000, 5.3)
x.tofile(f"{out}/speech.pcm")
with wave.open(f"{out}/speech.wav", "wb") as w:
    w.setnchannels(1); w.setsampwidth(2); w.setframerate(16000); w.writeframes(x.tobytes())
tone(8000, 5.3).tofile(f"{out}/speech8k.pcm")
PY
S=(--checkpoint "$tmp/run" --device cpu --sampler ddim --steps 3 --seed 4)
frames=$(( (5 * 16000 + 4800 + 320) / 640 ))  # round(84800 / 640) = 133

# jsonl: one complete record per frame, in order, with the sizes the docs give.
"$ethead" stream "${S[@]}" --summary-only < "$tmp/speech.pcm" > "$tmp/a.jsonl" 2> "$tmp/a.log" \
  || { cat "$tmp/a.log"; fail "stream"; }
"$py" - "$tmp/a.jsonl" "$frames" <<'PY' || fail "jsonl records"
import json, sys
lines = open(sys.argv[1]).read().splitlines()
assert len(lines) == int(sys.argv[2]), (len(lines), sys.argv[2])
for i, l in enumerate(lines):
    r = json.loads(l)
    assert r["frame"] == i and abs(r["time"] - i / 25) < 1e-6, r["frame"]
    assert len(r["exp"]) == 50 and len(r["jaw"]) == 3 and len(r["neck"]) == 3
PY
grep -q "stream: $frames frames" "$tmp/a.log" || { cat "$tmp/a.log"; fail "summary line"; }

# Chunks of 1 sample, 10 ms, 333 ms and the whole input: the same bytes.
for ms in 0.0625 10 333 60000; do
  "$ethead" stream "${S[@]}" --chunk-ms "$ms" < "$tmp/speech.pcm" > "$tmp/c$ms.jsonl" \
      2> "$tmp/c$ms.log" || { cat "$tmp/c$ms.log"; fail "chunk $ms ms"; }
  cmp -s "$tmp/a.jsonl" "$tmp/c$ms.jsonl" || fail "--chunk-ms $ms changed the frames"
done
# Per-window latency lines on standard error, one per window (5 windows).
[ "$(grep -c '^window ' "$tmp/c10.log")" -eq 5 ] || { cat "$tmp/c10.log"; fail "latency lines"; }

# npy: one (k, 56) float32 array per window, back to back, equal to the jsonl.
"$ethead" stream "${S[@]}" --summary-only --format npy < "$tmp/speech.pcm" > "$tmp/a.npy" \
  || fail "npy stream"
"$py" - "$tmp/a.npy" "$tmp/a.jsonl" <<'PY' || fail "npy records"
import json, sys
import numpy as np
parts = []
with open(sys.argv[1], "rb") as f:
    while f.peek(1):
        parts.append(np.load(f))
assert [p.shape for p in parts] == [(32, 56)] * 4 + [(5, 56)], [p.shape for p in parts]
assert all(p.dtype == np.float32 for p in parts)
a = np.concatenate(parts)
j = [json.loads(l) for l in open(sys.argv[2])]
ref = np.array([r["exp"] + r["jaw"] + r["neck"] for r in j], dtype=np.float32)
assert np.array_equal(a, ref), np.abs(a - ref).max()
PY

# A context and look-ahead of the whole utterance: the offline features, so
# `ethead infer`'s frames bit for bit (jsonl's %.9g round-trips float32).
"$ethead" stream "${S[@]}" --summary-only --context-ms 60000 --lookahead-ms 60000 \
    < "$tmp/speech.pcm" > "$tmp/exact.jsonl" || fail "exact stream"
mkdir "$tmp/in"; cp "$tmp/speech.wav" "$tmp/in/"
"$ethead" infer "${S[@]}" --input "$tmp/in/speech.wav" --output "$tmp/off" --quiet \
    > "$tmp/infer.log" 2>&1 || { cat "$tmp/infer.log"; fail "infer"; }
"$py" - "$tmp/exact.jsonl" "$tmp/off/speech.npz" "$tmp/a.jsonl" <<'PY' || fail "stream vs infer"
import json, sys
import numpy as np
off = np.load(sys.argv[2])
for path, exact in ((sys.argv[1], True), (sys.argv[3], False)):
    j = [json.loads(l) for l in open(path)]
    d = max(np.abs(np.array([r[k] for r in j], dtype=np.float32) - off[k]).max()
            for k in ("exp", "jaw", "neck"))
    print(f"{path.split('/')[-1]} vs infer: max diff {d:.3g}")
    assert not exact or d == 0, d
PY
# The WAV file as input gives the same frames as its raw PCM.
"$ethead" stream "${S[@]}" --summary-only --input "$tmp/speech.wav" --chunk-ms 40 > "$tmp/w.jsonl" \
  || fail "wav input"
cmp -s "$tmp/a.jsonl" "$tmp/w.jsonl" || fail "WAV input differs from its PCM"

# --rate 8000: resampled to 16 kHz while it streams; round(duration x 25) frames.
"$ethead" stream "${S[@]}" --summary-only --rate 8000 < "$tmp/speech8k.pcm" > "$tmp/r.jsonl" \
  || fail "--rate 8000"
[ "$(wc -l < "$tmp/r.jsonl")" -eq "$frames" ] || fail "--rate 8000 frame count"

expect_error() {  # <name> <message regex> <stdin> <args...>
  local name=$1 msg=$2 in=$3; shift 3
  local rc=0
  "$ethead" stream "$@" < "$in" > "$tmp/$name.out" 2> "$tmp/$name.err" || rc=$?
  [ "$rc" -ne 0 ] || fail "$name: exit 0"
  grep -Eq -- "$msg" "$tmp/$name.err" || { cat "$tmp/$name.err"; fail "$name: message"; }
}
# A stream that stops mid-sample: an error naming it; the frames before it complete.
head -c $(( 2 * 16000 * 3 + 1 )) "$tmp/speech.pcm" > "$tmp/odd.pcm"
expect_error odd "ended mid-sample: 96001 bytes" "$tmp/odd.pcm" "${S[@]}" --summary-only
"$py" -c "import json,sys; [json.loads(l) for l in open(sys.argv[1])]" "$tmp/odd.out" \
  || fail "odd: a broken record"
[ "$(wc -l < "$tmp/odd.out")" -eq 64 ] || fail "odd: the two full windows before the end"
expect_error rate0 "--rate 100 Hz is outside \[1000, 768000\]" "$tmp/speech.pcm" "${S[@]}" --rate 100
expect_error ratefile "a file's header gives its rate" /dev/null "${S[@]}" --rate 8000 \
    --input "$tmp/speech.wav"
expect_error empty "no audio: the input ended before its first sample" /dev/null "${S[@]}"
head -c 400 "$tmp/speech.pcm" > "$tmp/short.pcm"
expect_error short "too short \(200 samples" "$tmp/short.pcm" "${S[@]}"
expect_error format "--format: jsonl or npy, got 'csv'" /dev/null "${S[@]}" --format csv
expect_error chunk "--chunk-ms 0 is outside" /dev/null "${S[@]}" --chunk-ms 0

# A reader that closes the pipe: a clear error and a non-zero exit; the lines
# it read are complete records.
rc=0
{ "$ethead" stream "${S[@]}" --summary-only < "$tmp/speech.pcm" 2> "$tmp/pipe.err"; echo $? > "$tmp/pipe.rc"; } \
    | head -n 40 > "$tmp/pipe.out" || true
rc=$(cat "$tmp/pipe.rc")
[ "$rc" -ne 0 ] || fail "closed pipe: exit 0"
grep -q "closed by its reader (EPIPE)" "$tmp/pipe.err" || { cat "$tmp/pipe.err"; fail "EPIPE message"; }
"$py" -c "import json,sys; [json.loads(l) for l in open(sys.argv[1])]" "$tmp/pipe.out" \
  || fail "closed pipe: a broken record"
[ "$(wc -l < "$tmp/pipe.out")" -eq 40 ] || fail "closed pipe: lines"
echo "stream_cli_test: ok"
