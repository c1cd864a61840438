"""Reference log-Mel spectrograms from torchaudio (float64).

usage: mel_reference.py <signal.f32> <configs.json> <out_prefix>
configs.json holds a list of MelConfig objects (the C++ keys); for config i the
result (frames, n_mels) goes to <out_prefix><i>.f64 as float64, the same
transform run in float32 (what a Python user gets by default) to
<out_prefix><i>.f32ref.f64, and the filterbank (n_freqs, n_mels) to
<out_prefix><i>.fb.f64.
"""
import json
import sys

import numpy as np
import torch
import torchaudio

torch.set_num_threads(1)
# Everything in float64, the filterbank included, so the reference is exact to
# far below the tolerance.
torch.set_default_dtype(torch.float64)
signal = torch.from_numpy(np.fromfile(sys.argv[1], dtype=np.float32).astype(np.float64))
configs = json.load(open(sys.argv[2]))
windows = {
    "hann": torch.hann_window,
    "hamming": torch.hamming_window,
    "blackman": torch.blackman_window,
    "rectangular": lambda n, **kw: torch.ones(n, **kw),
}
for i, c in enumerate(configs):
    transform = torchaudio.transforms.MelSpectrogram(
        sample_rate=c["sample_rate"], n_fft=c["n_fft"], win_length=c["win_length"],
        hop_length=c["hop_length"], f_min=c["f_min"], f_max=c["f_max"], pad=0,
        n_mels=c["n_mels"], window_fn=windows[c["window"]], power=c["power"],
        normalized=False, center=c["center"], pad_mode=c["pad_mode"], onesided=True,
        norm=c["norm"], mel_scale=c["mel_scale"]).to(torch.float64)
    mel = transform(signal)  # (n_mels, frames)
    out = torch.log(mel + c["log_offset"]).T.contiguous().numpy()
    out.astype(np.float64).tofile(f"{sys.argv[3]}{i}.f64")
    mel32 = transform.to(torch.float32)(signal.to(torch.float32))
    out32 = torch.log(mel32 + c["log_offset"]).T.contiguous().numpy()
    out32.astype(np.float64).tofile(f"{sys.argv[3]}{i}.f32ref.f64")
    fb = transform.mel_scale.fb.numpy().astype(np.float64)
    fb.tofile(f"{sys.argv[3]}{i}.fb.f64")
    print(i, out.shape, fb.shape)
