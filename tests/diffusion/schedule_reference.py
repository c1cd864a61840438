"""DiffPoseTalk's cosine schedule and its 'sample'-target DDPM step, from the
formulas of its DiffusionSchedule and sample(), in float64 numpy; and DDIM's
update from Song et al. (2021) written directly in ε form.

usage: schedule_reference.py OUT.npz T
"""
import sys

import numpy as np

out_path, T = sys.argv[1], int(sys.argv[2])
s = 0.008
x = np.linspace(0, T, T + 1)
ab = np.cos(((x / T) + s) / (1 + s) * np.pi * 0.5) ** 2
ab = ab / ab[0]
betas = np.clip(1 - ab[1:] / ab[:-1], 0.0001, 0.999)
betas = np.concatenate([[0.0], betas])
alphas = 1 - betas
alpha_bars = np.exp(np.cumsum(np.log(alphas)))
sig = np.zeros(T + 1)
sig[1:] = np.sqrt((1 - alpha_bars[:-1]) / (1 - alpha_bars[1:]) * betas[1:])

rng = np.random.default_rng(0)
xt, x0, z = rng.standard_normal((3, 2, 5))
ddpm = {}
for t in [T, T // 2, 2, 1]:
    c0 = (1 - alpha_bars[t - 1]) * np.sqrt(alphas[t]) / (1 - alpha_bars[t])
    c1 = (1 - alphas[t]) * np.sqrt(alpha_bars[t - 1]) / (1 - alpha_bars[t])
    sigma = sig[t] if t > 1 else 0.0
    ddpm[t] = c0 * xt + c1 * x0 + sigma * z


def ddim(t, tp, eta):
    a, ap = alpha_bars[t], alpha_bars[tp]
    eps = (xt - np.sqrt(a) * x0) / np.sqrt(1 - a)
    sigma = eta * np.sqrt((1 - ap) / (1 - a)) * np.sqrt(1 - a / ap)
    return np.sqrt(ap) * x0 + np.sqrt(1 - ap - sigma ** 2) * eps + (sigma * z if tp > 0 else 0)


np.savez(out_path, betas=betas, alpha_bars=alpha_bars, posterior_std=sig, xt=xt, x0=x0, z=z,
         ddpm_T=ddpm[T], ddpm_half=ddpm[T // 2], ddpm_2=ddpm[2], ddpm_1=ddpm[1],
         ddim_0=ddim(T, T - T // 10, 0.0), ddim_1=ddim(T, T - T // 10, 1.0),
         ddim_last=ddim(T // 10, 0, 0.5))
