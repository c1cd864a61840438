"""Reference of the input enhancement (the paper's "Dual-Role Expressiveness
Enhancement", input side), written from the AdaLN formula of Huang & Belongie
with torch's own layer_norm:

  emotion' = LN(emotion) * (1 + gamma(enh)) + beta(enh),  [gamma, beta] = enh W_enh^T + b_enh
  scale, shift = 1 + gamma2, beta2,                      [gamma2, beta2] = emotion' W_emo^T + b_emo

usage: adaln_reference.py <in.npz> <out.npz>
"""
import sys

import numpy as np
import torch

src = np.load(sys.argv[1])
t = {k: torch.from_numpy(src[k]).double() for k in src.files}
eps = float(src["eps"])
e = t["emotion"]
g, b = (t["enh"] @ t["w_enh"].T + t["b_enh"]).chunk(2, -1)
e_mod = torch.nn.functional.layer_norm(e, (e.shape[-1],), eps=eps) * (1 + g) + b
g2, b2 = (e_mod @ t["w_emo"].T + t["b_emo"]).chunk(2, -1)
np.savez(sys.argv[2], emotion_mod=e_mod.float().numpy(), scale=(1 + g2).float().numpy(),
         shift=b2.float().numpy())
print("adaln_reference: ok")
