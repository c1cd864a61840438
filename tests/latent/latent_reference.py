"""Independent references for the latent space, written from the formulas:
the motion encoder (standardise, linear, learned positions, timm's pre-LN ViT
block, LayerNorm, mean over frames, linear, L2 normalisation), E_sp (the mean
of the speech encoder's frames, standardised, normalised), the symmetric InfoNCE of Oord et
al. / CLIP (cross-entropy of a bᵀ / tau against the diagonal, both ways),
top-k retrieval, the paper's L_emo = 2 − cos(sp, fm) − cos(sp, hm), and
SHA-256 (hashlib).

usage: latent_reference.py IN.npz OUT.npz
"""
import hashlib
import sys

import numpy as np
import torch
import torch.nn.functional as F

torch.set_grad_enabled(False)
z = dict(np.load(sys.argv[1]))
T = lambda k: torch.from_numpy(z[k]).double()
H, depth, tau = int(z["heads"]), int(z["depth"]), float(z["tau"])
out = {}


def sub(prefix):
    return {k[len(prefix):]: torch.from_numpy(v).double() for k, v in z.items()
            if k.startswith(prefix)}


def vit_block(w, x):
    B, N, C = x.shape
    h = F.layer_norm(x, (C,), w["norm1.weight"], w["norm1.bias"], eps=1e-6)
    qkv = (h @ w["attn.qkv.weight"].T + w["attn.qkv.bias"]).reshape(B, N, 3, H, C // H)
    q, k, v = qkv.permute(2, 0, 3, 1, 4)
    a = ((q @ k.transpose(-2, -1)) * (C // H) ** -0.5).softmax(-1)
    y = (a @ v).transpose(1, 2).reshape(B, N, C)
    x = x + y @ w["attn.proj.weight"].T + w["attn.proj.bias"]
    h = F.layer_norm(x, (C,), w["norm2.weight"], w["norm2.bias"], eps=1e-6)
    h = F.gelu(h @ w["mlp.fc1.weight"].T + w["mlp.fc1.bias"])
    return x + h @ w["mlp.fc2.weight"].T + w["mlp.fc2.bias"]


def encoder(w, x):
    x = (x - w["mean"]) / w["std"]
    h = x @ w["in_proj.weight"].T + w["in_proj.bias"] + w["pos"][: x.shape[1]]
    for i in range(depth):
        h = vit_block({k[len(f"blocks.{i}."):]: v for k, v in w.items()
                       if k.startswith(f"blocks.{i}.")}, h)
    C = h.shape[-1]
    h = F.layer_norm(h, (C,), w["norm.weight"], w["norm.bias"], eps=1e-6).mean(1)
    y = h @ w["out_proj.weight"].T + w["out_proj.bias"]
    return y / y.norm(dim=-1, keepdim=True)


def info_nce(a, b):
    logits = a @ b.T / tau
    n = a.shape[0]
    # -log softmax of the diagonal, rows (a -> b) and columns (b -> a).
    row = -(logits.diag() - torch.logsumexp(logits, 1))
    col = -(logits.diag() - torch.logsumexp(logits, 0))
    return (row.mean() + col.mean()) / 2


def top_k(q, keys, k):
    sim = q @ keys.T
    hits = 0
    for i in range(sim.shape[0]):
        better_or_equal = int((sim[i] >= sim[i, i]).sum())
        hits += better_or_equal <= k
    return hits / sim.shape[0]


fm = encoder(sub("face."), T("face_x"))
hm = encoder(sub("head."), T("head_x"))
sp = (T("speech").mean(1) - T("speech.mean")) / T("speech.std")
sp = sp / sp.norm(dim=-1, keepdim=True)
out["fm"], out["hm"], out["sp"] = fm, hm, sp
out["emo"] = (2 - (sp * fm).sum(-1) - (sp * hm).sum(-1)).mean()
a, b = T("a"), T("b")
out["infonce"] = info_nce(a, b)
for k in (1, 5):
    out[f"top{k}"] = torch.tensor(top_k(a, b, k))
out["sha_abc"] = np.frombuffer(hashlib.sha256(z["bytes"].tobytes()).hexdigest().encode(), np.uint8)
np.savez(sys.argv[2], **{k: (v.numpy() if torch.is_tensor(v) else v) for k, v in out.items()})
