"""Writes test audio files with python-soundfile (an independent encoder).

usage: write_audio.py <spec.json>
spec.json: a list of {"path", "rate", "channels", "seconds", "format", "subtype",
"freqs": [Hz per channel], "amps": [per channel]} objects; channel c holds
amps[c] * sin(2 pi freqs[c] t). "special": "empty" writes zero frames, "nan"
puts a NaN at frame 100, "text" writes a text file instead of audio, "truncate"
cuts the encoded file to half its bytes.
"""
import json
import sys

import numpy as np
import soundfile as sf

for s in json.load(open(sys.argv[1])):
    if s.get("special") == "text":
        open(s["path"], "w").write("this is not audio\n" * 20)
        continue
    n = 0 if s.get("special") == "empty" else int(round(s["seconds"] * s["rate"]))
    t = np.arange(n) / s["rate"]
    data = np.stack([a * np.sin(2 * np.pi * f * t) for f, a in zip(s["freqs"], s["amps"])], 1)
    if s.get("special") == "nan":
        data[100, 0] = np.nan
    sf.write(s["path"], data.astype(np.float64), s["rate"], format=s["format"],
             subtype=s["subtype"])
    if s.get("special") == "truncate":
        data = open(s["path"], "rb").read()
        open(s["path"], "wb").write(data[:len(data) // 2])
