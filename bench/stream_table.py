"""The latency table of docs/streaming.md from `ethead stream --report` files.

usage: stream_table.py <report.json> ...

Per report (one sampler): windows, "received -> written" (the time from the
moment the audio a window waits for had arrived to its frames written) as
median / 95th percentile / max, the first frame's delay (from its audio's
arrival to it written: the window's audio plus the look-ahead plus that
latency) median and max, the theoretical floor of that delay (the window's
audio plus the look-ahead), and the two goals: real time (every window
generated in less than its own audio) and the first frame's delay within the
floor + 50 ms.
"""
import json
import sys

rows = []
for path in sys.argv[1:]:
    r = json.load(open(path))
    o, s = r["options"], r["summary"]
    lat = [w["latency_ms"] for w in r["windows"]]
    win_ms = 1000 * 32 / 25
    sampler = o["sampler"]["kind"].upper()
    steps = o["sampler"]["sampling_steps"] or 500
    rows.append((sampler != "DDPM", steps, [
        f"{sampler} {steps}", str(s["windows"]), f"{s['latency_ms_p50']:.1f}",
        f"{s['latency_ms_p95']:.1f}", f"{s['latency_ms_max']:.1f}",
        f"{s['first_frame_delay_ms_p50']:.0f}", f"{s['first_frame_delay_ms_max']:.0f}",
        f"{s['floor_ms']:.0f}",
        "yes" if max(lat) < win_ms else "no",
        "yes" if s["first_frame_delay_ms_max"] <= s["floor_ms"] + 50 else "no"]))
rows.sort()
dev = json.load(open(sys.argv[1]))
print(f"device: {dev['device']} {' '.join(dev.get('cuda_devices', []))}, "
      f"{dev.get('threads', '?')} CPU threads, border blend "
      f"{dev['options']['sampler']['border_blend']}, bf16 {dev['options']['execution']['bf16']}\n")
print("| sampler | windows | received → written, median (ms) | p95 | max | first frame's delay, "
      "median (ms) | max | floor (ms) | real time | within floor + 50 ms |")
print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |")
for _, _, cells in rows:
    print("| " + " | ".join(cells) + " |")
