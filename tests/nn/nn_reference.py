"""PyTorch's own modules as the reference for ethead's nn blocks.

usage: nn_reference.py IN.npz OUT.npz
IN holds the weights ethead initialised (under their state-dict names, with a
prefix per case) and the inputs; OUT receives PyTorch's outputs.
"""
import sys

import numpy as np
import torch

torch.set_grad_enabled(False)
z = dict(np.load(sys.argv[1]))
T = lambda k: torch.from_numpy(z[k])
out = {}


def sub(prefix):
    return {k[len(prefix):]: torch.from_numpy(v) for k, v in z.items() if k.startswith(prefix)}


E, H = int(z["E"]), int(z["H"])

# self-attention with a boolean attention mask and a key padding mask
mha = torch.nn.MultiheadAttention(E, H, batch_first=True)
mha.load_state_dict(sub("self."))
mha.eval()
out["self"] = mha(T("x"), T("x"), T("x"), attn_mask=T("causal"), key_padding_mask=T("pad"),
                  need_weights=False)[0].numpy()

# cross-attention with the alignment mask and an additive mask
mha.load_state_dict(sub("cross."))
out["cross"] = mha(T("x"), T("mem"), T("mem"), attn_mask=T("align"), need_weights=False)[0].numpy()
out["cross_add"] = mha(T("x"), T("mem"), T("mem"), attn_mask=T("additive"),
                       need_weights=False)[0].numpy()

for name, norm_first in [("post", False), ("pre", True)]:
    layer = torch.nn.TransformerDecoderLayer(E, H, dim_feedforward=int(z["F"]), dropout=0.1,
                                             activation="gelu", batch_first=True,
                                             norm_first=norm_first)
    dec = torch.nn.TransformerDecoder(layer, num_layers=int(z["L"]))
    dec.load_state_dict(sub(name + "."))
    dec.eval()
    out[name] = dec(T("x"), T("mem"), tgt_mask=T("causal"), memory_mask=T("align"),
                    tgt_key_padding_mask=T("pad")).numpy()

mlp = torch.nn.Sequential(torch.nn.Linear(E, 2 * E), torch.nn.GELU(), torch.nn.Linear(2 * E, 7))
mlp.load_state_dict(sub("mlp."))
out["mlp"] = mlp(T("x")).numpy()

# AdaLN from its formula: LN without affine, then (1 + gamma) and beta from a linear map
W, b = T("ada.proj.weight"), T("ada.proj.bias")
for key, cond in [("ada_seq", T("cond")[:, None, :]), ("ada_frame", T("cond_frames"))]:
    gb = cond @ W.T + b
    gamma, beta = gb[..., :E], gb[..., E:]
    out[key] = (torch.nn.functional.layer_norm(T("x"), (E,)) * (1 + gamma) + beta).numpy()

# timestep embedding: the vanilla sinusoidal table row, then Linear-GELU-Linear
steps = T("steps")
d = E
pos = np.arange(int(z["steps_max"]) + 1)[:, None]
div = np.exp(np.arange(0, d, 2) * (-np.log(10000.0) / d))
pe = np.zeros((len(pos), d))
pe[:, 0::2] = np.sin(pos * div)
pe[:, 1::2] = np.cos(pos * div)
mlp2 = torch.nn.Sequential(torch.nn.Linear(E, E), torch.nn.GELU(), torch.nn.Linear(E, E))
mlp2.load_state_dict(sub("temb.map."))
out["pe"] = pe.astype(np.float32)
out["temb"] = mlp2(torch.from_numpy(pe[steps.numpy()].astype(np.float32))).numpy()
np.savez(sys.argv[2], **out)
