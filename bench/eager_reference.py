#!/usr/bin/env python3
"""The talking-head generators of ethead in eager PyTorch: a reference for tests and speed.

Written from the architecture (docs/talking-head.md, the paper's "Architecture") with
PyTorch's own modules: nn.Linear, nn.TransformerDecoder (post-LN, exact GELU, batch first),
layer_norm. It loads an ethead checkpoint folder (config.json, model.safetensors) and samples
as the C++ generator does: the same windows of T_w frames after T_p prefix frames, the same
DDPM / DDIM coefficients (computed here from their formulas), and the same order of noise
draws from a generator seeded the same way, so a seed gives the same noise on one device type.

  eager_reference.py check <checkpoint> <case.npz> [--sampler ddpm|ddim] [--steps N]
                     [--seed S] [--row-seeds S1,S2,...] [--atol A]
      case.npz (written by the C++ test): the inputs content (B, N, C), emotion (B, N, E),
      shape (B, 100), lengths (B,), and the C++ result face (B, N, 51), head (B, N, 6), in the
      network's normalised space. Exits 1 when they differ by more than --atol on any real
      (unpadded) frame.
  eager_reference.py bench <checkpoint> [--device cuda] [--seconds 10] [--ddpm-steps N] [--bf16]
      frames per second of the DDPM sampler (scaled from N steps when given) and of DDIM at
      50 and 10 steps, at batch 1, as JSON: the eager baseline of `ethead bench`.
"""
import argparse
import contextlib
import json
import math
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

_DTYPES = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "I32": np.int32,
           "BOOL": np.bool_, "F16": np.float16, "U8": np.uint8}


def load_safetensors(path):
    with open(path, "rb") as f:
        data = f.read()
    n = int.from_bytes(data[:8], "little")
    header = json.loads(data[8:8 + n])
    base = 8 + n
    out = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        a, b = info["data_offsets"]
        arr = np.frombuffer(data[base + a:base + b], dtype=_DTYPES[info["dtype"]])
        out[name] = torch.from_numpy(arr.reshape(info["shape"]).copy())
    return out


class Mlp(nn.Sequential):
    def __init__(self, i, h, o):
        super().__init__(nn.Linear(i, h), nn.GELU(), nn.Linear(h, o))


class AdaLayerNorm(nn.Module):
    def __init__(self, dim, cond_dim):
        super().__init__()
        self.dim = dim
        self.proj = nn.Linear(cond_dim, 2 * dim)

    def forward(self, x, cond):
        c = cond.unsqueeze(1) if cond.dim() == 2 else cond
        g, b = self.proj(c).chunk(2, -1)
        return F.layer_norm(x, (self.dim,), eps=1e-5) * (1 + g) + b


class TimestepEmbedding(nn.Module):
    def __init__(self, num_steps, dim):
        super().__init__()
        pos = torch.arange(num_steps + 1, dtype=torch.float64).unsqueeze(1)
        div = torch.exp(torch.arange(0, dim, 2, dtype=torch.float64) * (-math.log(10000.0) / dim))
        pe = torch.zeros(num_steps + 1, dim, dtype=torch.float64)
        pe[:, 0::2] = torch.sin(pos * div)
        pe[:, 1::2] = torch.cos(pos * div)
        self.register_buffer("pe", pe.float())
        self.map = Mlp(dim, dim, dim)

    def forward(self, steps):
        return self.map(self.pe[steps])


class Denoiser(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        e, length = c["width"], c["prefix"] + c["window"]
        self.motion_proj = nn.Linear(c["motion_dim"], e)
        self.shape_proj = nn.Linear(c["shape_dim"], e)
        self.content_proj = nn.Linear(c["content_dim"], e)
        if c["cond_motion_dim"] > 0:
            self.cond_proj = nn.Linear(c["cond_motion_dim"], e)
        self.time_embed = TimestepEmbedding(c["num_timesteps"], e)
        self.pos_embed = nn.Parameter(torch.zeros(1, length, e))
        self.start_motion = nn.Parameter(torch.zeros(1, c["prefix"], c["motion_dim"]))
        self.start_content = nn.Parameter(torch.zeros(1, c["prefix"], c["content_dim"]))
        # Motion frame i sees only speech frame i (True = not attended, PyTorch's convention).
        self.register_buffer("alignment_mask", ~torch.eye(length, dtype=torch.bool))
        layer = nn.TransformerDecoderLayer(e, c["heads"], c["ff_mult"] * e, c["dropout"],
                                           activation="gelu", batch_first=True)
        self.decoder = nn.TransformerDecoder(layer, c["layers"])
        self.emotion_norm = AdaLayerNorm(e, c["emotion_dim"])
        if c["enhancement_dim"] > 0:
            self.enhancement_norm = AdaLayerNorm(c["emotion_dim"], c["enhancement_dim"])
        self.head = Mlp(e, e // 2, c["motion_dim"])

    def forward(self, motion, steps, shape, content, emotion, padding, cond_motion=None,
                enhancement=None):
        h = self.motion_proj(motion)
        h = h + (self.time_embed(steps) + self.shape_proj(shape)).unsqueeze(1) + self.pos_embed
        if cond_motion is not None:
            h = h + self.cond_proj(cond_motion)
        memory = self.content_proj(content)
        h = self.decoder(h, memory, memory_mask=self.alignment_mask,
                         tgt_key_padding_mask=padding)
        if enhancement is not None:
            emotion = self.enhancement_norm(emotion, enhancement)
        return self.head(self.emotion_norm(h, emotion))


def alpha_bars(sc):
    """ᾱ_0..ᾱ_T of the schedule (cosine: Nichol & Dhariwal, β clipped to [1e-4, 0.999])."""
    T = sc["num_timesteps"]
    if sc["kind"] == "cosine":
        s = sc["cosine_s"]
        f = [math.cos((t / T + s) / (1 + s) * math.pi / 2) ** 2 for t in range(T + 1)]
        betas = [0.0] + [min(max(1 - f[t] / f[t - 1], 1e-4), 0.999) for t in range(1, T + 1)]
    else:
        b1, bT = sc["beta_1"], sc["beta_T"]
        betas = [0.0] + [b1 if T == 1 else b1 + (bT - b1) * (t - 1) / (T - 1)
                         for t in range(1, T + 1)]
    ab, acc = [1.0], 0.0
    for t in range(1, T + 1):
        acc += math.log(1 - betas[t])
        ab.append(math.exp(acc))
    return betas, ab


def sampler_steps(sc, kind, n):
    """(t, c_xt, c_x0, c_noise) per step: x_prev = c_xt x_t + c_x0 x̂₀ + c_noise z."""
    T = sc["num_timesteps"]
    betas, ab = alpha_bars(sc)
    out = []
    if kind == "ddpm":  # the posterior q(x_{t-1} | x_t, x̂₀) of Ho et al.
        for t in range(T, 0, -1):
            var = (1 - ab[t - 1]) / (1 - ab[t]) * betas[t]
            out.append((t, math.sqrt(1 - betas[t]) * (1 - ab[t - 1]) / (1 - ab[t]),
                        math.sqrt(ab[t - 1]) * betas[t] / (1 - ab[t]),
                        math.sqrt(var) if t > 1 else 0.0))
        return out
    n = n or T
    ts = [int(math.floor(T - k * T / n + 0.5)) for k in range(n)] + [0]
    for t, tp in zip(ts[:-1], ts[1:]):  # DDIM, η = 0 (Song et al.)
        d = math.sqrt(1 - ab[tp])
        out.append((t, d / math.sqrt(1 - ab[t]),
                    math.sqrt(ab[tp]) - d * math.sqrt(ab[t]) / math.sqrt(1 - ab[t]), 0.0))
    return out


def window_slice(x, start, prefix, window, start_prefix):
    n = x.shape[1]
    parts, frm = [], start - prefix
    if frm < 0:
        parts.append(start_prefix[:, prefix + frm:])
    a, b = max(frm, 0), min(start + window, n)
    if b > a:
        parts.append(x[:, a:b])
    missing = start + window - max(b, a)
    if missing > 0:
        parts.append(x[:, n - 1:n].expand(-1, missing, -1))
    return torch.cat(parts, 1)


class Generators:
    def __init__(self, checkpoint, device):
        with open(f"{checkpoint}/config.json") as f:
            cfg = json.load(f)["model"]
        tensors = load_safetensors(f"{checkpoint}/model.safetensors")
        self.schedule = cfg["schedule"]
        # The model config states the window, prefix and timesteps once and
        # derives the denoisers' motion widths (model::TalkingHeadConfig).
        face_dim = 50 + cfg["jaw_dims"]
        shared = {"window": cfg["window"], "prefix": cfg["prefix"], "shape_dim": 100,
                  "num_timesteps": cfg["schedule"]["num_timesteps"]}
        face = dict(cfg["face"], **shared, motion_dim=face_dim, cond_motion_dim=0)
        head = dict(cfg["head"], **shared, motion_dim=6, cond_motion_dim=face_dim)
        self.face, self.head = Denoiser(face), Denoiser(head)
        for name, net in (("face", self.face), ("head", self.head)):
            state = {k[len(name) + 1:]: v for k, v in tensors.items() if k.startswith(name + ".")}
            net.load_state_dict(state, strict=True)
            net.to(device).eval()
        self.device = torch.device(device)

    def window(self, net, steps, prefix, x, cond, noise):
        b, tp = x.shape[0], net.c["prefix"]
        for t, c_xt, c_x0, c_noise in steps:
            x0 = net(torch.cat([prefix, x], 1),
                     torch.full((b,), t, dtype=torch.long, device=x.device), **cond)[:, tp:]
            x = x * c_xt + x0 * c_x0
            if c_noise != 0:
                x = x + noise(x.shape) * c_noise
        return x

    def blend(self, net, steps, prefix, x, cond, k):
        """Offset blend at a border: frame j < k moves by (p - p_hat)(1 - j/k), where p is the
        last prefix frame and p_hat the network's prediction of it at the last step's t."""
        if k <= 0:
            return x
        tp, tw = net.c["prefix"], net.c["window"]
        t_last = steps[-1][0]
        out = net(torch.cat([prefix, x], 1),
                  torch.full((x.shape[0],), t_last, dtype=torch.long, device=x.device), **cond)
        delta = prefix[:, tp - 1:tp] - out[:, tp - 1:tp]
        w = torch.clamp(1 - torch.arange(tw, device=x.device, dtype=x.dtype) / min(k, tw), min=0)
        return x + delta * w.view(1, tw, 1)

    def sample(self, content, emotion, shape, lengths, steps, seed, row_seeds=None,
               border_blend=0):
        dev = self.device
        b, n = content.shape[:2]
        tw, tp = self.face.c["window"], self.face.c["prefix"]
        df, dh = self.face.c["motion_dim"], self.head.c["motion_dim"]
        gen = torch.Generator(device=dev)
        gen.manual_seed(seed)

        def noise(size, g=gen):
            return torch.randn(size, generator=g, device=dev)

        if row_seeds is None:
            face_T, head_T = noise((b, tw, df)), noise((b, tw, dh))
        else:
            f, h = [], []
            for s in row_seeds:
                g = torch.Generator(device=dev)
                g.manual_seed(int(s))
                f.append(noise((1, tw, df), g))
                h.append(noise((1, tw, dh), g))
            face_T, head_T = torch.cat(f), torch.cat(h)
        windows = (n + tw - 1) // tw
        valid = (torch.arange(windows * tw).unsqueeze(0) < lengths.unsqueeze(1)).to(dev)
        first_emotion = emotion[:, :1].expand(-1, tp, -1)
        face_prefix = self.face.start_motion.expand(b, -1, -1)
        head_prefix = self.head.start_motion.expand(b, -1, -1)
        face_out, head_out = [], []
        for w in range(windows):
            start = w * tw
            base = {
                "shape": shape,
                "emotion": window_slice(emotion, start, tp, tw, first_emotion),
                "padding": ~window_slice(valid.unsqueeze(-1), start, tp, tw,
                                         torch.ones(b, tp, 1, dtype=torch.bool,
                                                    device=dev)).squeeze(-1),
            }
            fc = dict(base, content=window_slice(content, start, tp, tw,
                                                 self.face.start_content.expand(b, -1, -1)))
            f = self.window(self.face, steps, face_prefix, face_T, fc, noise)
            if w > 0:
                f = self.blend(self.face, steps, face_prefix, f, fc, border_blend)
            hc = dict(base, content=window_slice(content, start, tp, tw,
                                                 self.head.start_content.expand(b, -1, -1)),
                      cond_motion=torch.cat([face_prefix, f], 1))
            h = self.window(self.head, steps, head_prefix, head_T, hc, noise)
            if w > 0:
                h = self.blend(self.head, steps, head_prefix, h, hc, border_blend)
            face_out.append(f)
            head_out.append(h)
            if tp > 0:
                face_prefix, head_prefix = f[:, tw - tp:], h[:, tw - tp:]
        return torch.cat(face_out, 1)[:, :n], torch.cat(head_out, 1)[:, :n]


def check(args):
    case = np.load(args.case)
    g = Generators(args.checkpoint, args.device)
    dev = g.device
    kind = args.sampler
    steps = sampler_steps(g.schedule, kind, args.steps)
    row_seeds = [int(s) for s in args.row_seeds.split(",")] if args.row_seeds else None
    lengths = torch.from_numpy(case["lengths"]).long()
    inputs = [torch.from_numpy(case[k]).to(dev) for k in ("content", "emotion", "shape")]
    with torch.inference_mode():
        face, head = g.sample(*inputs, lengths, steps, args.seed, row_seeds, args.border_blend)
        face, head = face.cpu(), head.cpu()
    worst = 0.0
    for name, ours in (("face", face), ("head", head)):
        theirs = torch.from_numpy(case[name])
        for i, t in enumerate(lengths.tolist()):
            d = (ours[i, :t] - theirs[i, :t]).abs().max().item()
            worst = max(worst, d)
            print(f"{name} row {i} ({t} frames): max |C++ - eager| = {d:.3g}")
    print(f"eager_reference check ({kind}, {len(steps)} steps, border_blend {args.border_blend}, {dev}): worst {worst:.3g}, "
          f"tolerance {args.atol:g}")
    return 0 if worst <= args.atol else 1


def bench(args):
    dev = torch.device(args.device)
    g = Generators(args.checkpoint, args.device)
    c = g.face.c
    frames = int(round(args.seconds * 25))
    gen = torch.Generator(device=dev)
    gen.manual_seed(1)
    content = torch.randn(1, frames, c["content_dim"], generator=gen, device=dev)
    emotion = torch.randn(1, frames, c["emotion_dim"], generator=gen, device=dev)
    shape = torch.zeros(1, c["shape_dim"], device=dev)
    lengths = torch.tensor([frames])

    def sync():
        if dev.type == "cuda":
            torch.cuda.synchronize()

    def fps(steps, scale):
        def run(s):
            amp = (torch.autocast("cuda", dtype=torch.bfloat16)
                   if args.bf16 and dev.type == "cuda" else contextlib.nullcontext())
            with torch.inference_mode(), amp:
                g.sample(content, emotion, shape, lengths, s, 0)
        run(sampler_steps(g.schedule, "ddim", 2))  # warm-up: allocator, cuBLAS
        sync()
        t0 = time.perf_counter()
        run(steps)
        sync()
        return frames / ((time.perf_counter() - t0) * scale)

    out = {"implementation": "eager PyTorch (bench/eager_reference.py)",
           "device": str(dev), "torch": torch.__version__, "seconds": args.seconds,
           "bf16": args.bf16}
    T = g.schedule["num_timesteps"]
    if args.ddpm_steps and args.ddpm_steps < T:
        ddpm, scale = sampler_steps(g.schedule, "ddim", args.ddpm_steps), T / args.ddpm_steps
        out["ddpm_scaled_from_steps"] = args.ddpm_steps
    else:
        ddpm, scale = sampler_steps(g.schedule, "ddpm", 0), 1.0
    out["ddpm_fps_batch1"] = fps(ddpm, scale)
    for n in (50, 10):
        out[f"ddim{n}_fps_batch1"] = fps(sampler_steps(g.schedule, "ddim", n), 1.0)
    print(json.dumps(out, indent=2))
    return 0


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="mode", required=True)
    c = sub.add_parser("check")
    c.add_argument("checkpoint")
    c.add_argument("case")
    c.add_argument("--device", default="cpu")
    c.add_argument("--sampler", default="ddpm", choices=("ddpm", "ddim"))
    c.add_argument("--steps", type=int, default=0)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--row-seeds", default="")
    c.add_argument("--border-blend", type=int, default=0)
    c.add_argument("--atol", type=float, default=1e-4)
    b = sub.add_parser("bench")
    b.add_argument("checkpoint")
    b.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    b.add_argument("--seconds", type=float, default=10.0)
    b.add_argument("--ddpm-steps", type=int, default=0)
    b.add_argument("--bf16", action="store_true")
    a = p.parse_args()
    torch.manual_seed(0)
    return check(a) if a.mode == "check" else bench(a)


if __name__ == "__main__":
    sys.exit(main())
