"""torchaudio's side of the Mel benchmark: the same signal, the same config, one thread.

usage: mel_torchaudio_bench.py <signal.f32> <config.json> <repeats>
Prints "torchaudio_mel_seconds <best wall> <best thread cpu>" (seconds).
"""
import json
import sys
import time

import numpy as np
import torch
import torchaudio

torch.set_num_threads(1)
x = torch.from_numpy(np.fromfile(sys.argv[1], dtype=np.float32))
c = json.load(open(sys.argv[2]))
t = torchaudio.transforms.MelSpectrogram(
    sample_rate=c["sample_rate"], n_fft=c["n_fft"], win_length=c["win_length"],
    hop_length=c["hop_length"], f_min=c["f_min"], f_max=c["f_max"], n_mels=c["n_mels"],
    power=c["power"], center=c["center"], pad_mode=c["pad_mode"], norm=c["norm"],
    mel_scale=c["mel_scale"])
best, best_cpu = float("inf"), float("inf")
with torch.inference_mode():
    for _ in range(int(sys.argv[3])):
        start, start_cpu = time.perf_counter(), time.thread_time()
        y = torch.log(t(x) + c["log_offset"]).T.contiguous()
        best = min(best, time.perf_counter() - start)
        best_cpu = min(best_cpu, time.thread_time() - start_cpu)
print("torchaudio_mel_seconds", best, best_cpu, "shape", tuple(y.shape))
