"""Reference for tests/train/optimizer_test.cc: torch.optim.AdamW and
torch.nn.utils.clip_grad_norm_ on the parameters and gradients in an .npz.

usage: adamw_reference.py <in.npz> <out.npz>
in:  p<i> initial parameters, g<k>_<i> the gradient of parameter i at step k,
     lrs (K,) the learning rate of each step, hyper (6,) = lr, beta1, beta2,
     eps, weight_decay, max_norm; optional decay (n,) 1/0: parameter i in the
     decayed group or in DINO's group without weight decay (get_params_groups)
out: p<i> after the K steps, norm<k> the pre-clipping total norm of step k
"""
import sys

import numpy as np
import torch

data = np.load(sys.argv[1])
lr, b1, b2, eps, wd, max_norm = [float(x) for x in data["hyper"]]
n = len([k for k in data.files if k.startswith("p")])
params = [torch.nn.Parameter(torch.from_numpy(data[f"p{i}"].astype(np.float64))) for i in range(n)]
decay = data["decay"] if "decay" in data.files else np.ones(n)
groups = [{"params": [p for p, d in zip(params, decay) if d]},
          {"params": [p for p, d in zip(params, decay) if not d], "weight_decay": 0.0}]
opt = torch.optim.AdamW([g for g in groups if g["params"]], lr=lr, betas=(b1, b2), eps=eps,
                        weight_decay=wd)
out = {}
for k, step_lr in enumerate(data["lrs"]):
    for i, p in enumerate(params):
        p.grad = torch.from_numpy(data[f"g{k}_{i}"].astype(np.float64))
    out[f"norm{k}"] = np.array(torch.nn.utils.clip_grad_norm_(params, max_norm).item())
    for g in opt.param_groups:
        g["lr"] = float(step_lr)
    opt.step()
for i, p in enumerate(params):
    out[f"p{i}"] = p.detach().numpy()
np.savez(sys.argv[2], **out)
