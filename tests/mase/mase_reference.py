"""Independent references for MASE's blocks, written from the formulas of the
methods they follow (timm's ViT block, PyTorch's TransformerDecoderLayer for
the fusion, DINO's DINOHead / DINOLoss / centre update, MAE's sin-cos table,
the paper's L_reg, DINO's cosine momentum).

usage: mase_reference.py IN.npz OUT.npz
"""
import sys

import numpy as np
import torch
import torch.nn.functional as F

torch.set_grad_enabled(False)
z = dict(np.load(sys.argv[1]))
T = lambda k: torch.from_numpy(z[k])
out = {}
E, H = int(z["E"]), int(z["H"])


def sub(prefix):
    return {k[len(prefix):]: torch.from_numpy(v) for k, v in z.items() if k.startswith(prefix)}


# timm's Block: x + attn(norm1(x)); x + mlp(norm2(x)); Attention with fused qkv.
def vit_block(w, x, pad=None):
    B, N, C = x.shape
    h = F.layer_norm(x, (C,), w["norm1.weight"], w["norm1.bias"], eps=1e-6)
    qkv = (h @ w["attn.qkv.weight"].T + w["attn.qkv.bias"]).reshape(B, N, 3, H, C // H)
    q, k, v = qkv.permute(2, 0, 3, 1, 4)
    a = (q @ k.transpose(-2, -1)) * (C // H) ** -0.5
    if pad is not None:
        a = a.masked_fill(pad[:, None, None, :], float("-inf"))
    a = a.softmax(-1)
    y = (a @ v).transpose(1, 2).reshape(B, N, C)
    x = x + y @ w["attn.proj.weight"].T + w["attn.proj.bias"]
    h = F.layer_norm(x, (C,), w["norm2.weight"], w["norm2.bias"], eps=1e-6)
    h = F.gelu(h @ w["mlp.fc1.weight"].T + w["mlp.fc1.bias"])
    return x + h @ w["mlp.fc2.weight"].T + w["mlp.fc2.bias"]


out["vit"] = vit_block(sub("vit."), T("x")).numpy()
out["vit_pad"] = vit_block(sub("vit."), T("x"), T("pad")).numpy()

# Fusion: PyTorch's pre-LN TransformerDecoderLayer (eps 1e-6) with a memory
# key padding mask: per sample the visual tokens or the placeholders.
fw = sub("fusion.")
layers = int(z["fusion_layers"])
dec = torch.nn.ModuleList([
    torch.nn.TransformerDecoderLayer(E, H, dim_feedforward=4 * E, dropout=0.0, activation="gelu",
                                     batch_first=True, norm_first=True, layer_norm_eps=1e-6)
    for _ in range(layers)])
dec.load_state_dict({k[len("layers."):]: v for k, v in fw.items() if k.startswith("layers.")})
dec.eval()
audio, visual, dropped = T("audio"), T("visual"), T("dropped")
B = audio.shape[0]
ph = fw["placeholder_tokens"][None].expand(B, -1, -1)
memory = torch.cat([visual, ph], 1)
pad = torch.cat([dropped[:, None].expand(B, visual.shape[1]),
                 ~dropped[:, None].expand(B, ph.shape[1])], 1)
x = audio
for layer in dec:
    x = layer(x, memory, memory_key_padding_mask=pad)
out["fusion"] = F.layer_norm(x, (E,), fw["norm.weight"], fw["norm.bias"], eps=1e-6).numpy()
# Without a visual sequence: placeholders only.
x = audio
for layer in dec:
    x = layer(x, ph)
out["fusion_audio_only"] = F.layer_norm(x, (E,), fw["norm.weight"], fw["norm.bias"],
                                        eps=1e-6).numpy()

# DINO's DINOHead: mlp, F.normalize, weight_norm(Linear(bias=False)).
hw = sub("head.")
nl = int(z["head_layers"])
layers_ = []
for i in range(nl):
    W, b = hw[f"mlp.{2 * i}.weight"], hw[f"mlp.{2 * i}.bias"]
    layers_ += [torch.nn.Linear(W.shape[1], W.shape[0]), torch.nn.GELU()]
    layers_[-2].weight.copy_(W)
    layers_[-2].bias.copy_(b)
mlp = torch.nn.Sequential(*layers_[:-1])
last = torch.nn.utils.weight_norm(torch.nn.Linear(hw["last_layer.weight_v"].shape[1],
                                                  hw["last_layer.weight_v"].shape[0], bias=False))
last.weight_g.copy_(hw["last_layer.weight_g"])
last.weight_v.copy_(hw["last_layer.weight_v"])
h = F.normalize(mlp(T("cls")), dim=-1, p=2)
out["head"] = last(h).numpy()

# DINOLoss for one student and one teacher view, and its centre update.
s, t, c = T("student_logits"), T("teacher_logits"), T("centre")
tau_s, tau_t, m = float(z["tau_s"]), float(z["tau_t"]), float(z["centre_m"])
q = F.softmax((t - c) / tau_t, dim=-1)
out["dino_loss"] = torch.sum(-q * F.log_softmax(s / tau_s, dim=-1), dim=-1).mean().numpy()
out["centre"] = (c * m + t.mean(0, keepdim=True).squeeze(0) * (1 - m)).numpy()

# L_reg = (1/M) sum_masked ||z_i - zhat_i||^2.
zs, zt, mask = T("zs"), T("zt"), T("mask")
out["reg"] = np.array(sum(float(((zs[b, n] - zt[b, n]) ** 2).sum())
                          for b in range(zs.shape[0]) for n in range(zs.shape[1]) if mask[b, n])
                      / float(mask.sum()))

# MAE's get_1d_sincos_pos_embed_from_grid, and the separable audio grid.
def sincos(d, pos):
    omega = np.arange(d // 2, dtype=np.float64) / (d / 2.0)
    omega = 1.0 / 10000 ** omega
    o = np.einsum("m,d->md", pos.reshape(-1).astype(np.float64), omega)
    return np.concatenate([np.sin(o), np.cos(o)], axis=1)


tp, fp = int(z["tp"]), int(z["fp"])
tt, ff = np.meshgrid(np.arange(tp), np.arange(fp), indexing="ij")
out["audio_pos"] = np.concatenate([sincos(E // 2, tt), sincos(E // 2, ff)], 1).astype(np.float32)

# DINO's cosine_scheduler for the momentum, per step.
base, final, total = float(z["ema_base"]), float(z["ema_final"]), int(z["ema_total"])
steps = np.arange(total + 1)
out["momentum"] = final + 0.5 * (base - final) * (1 + np.cos(np.pi * steps / total))

np.savez(sys.argv[2], **{k: np.asarray(v) for k, v in out.items()})
