"""Where one denoiser step's GPU time goes (docs/performance.md, "GPU").

The step the C++ sampler replays, written with PyTorch ops at the paper's size
(8 post-LN decoder blocks of width 512, 8 heads, feed-forward 2048, 36 frames):
motion and timestep embeddings plus the window's frame embedding, per block
self-attention, the precomputed aligned cross-attention output added, the
feed-forward block, then the AdaLN-modulated output MLP. Weights are random:
the time does not depend on them. Each configuration is captured as a CUDA
graph and timed over many replays; at batch 256 the kernels are also profiled.

    python3 bench/step_profile.py [--batches 1 256] [--profile]

Modes: fp32; bf16 (autocast with the linear weights already bf16, as the C++
bf16 graph runs them); pure_bf16 (every tensor bf16, for comparison); tf32
(fp32 with TF32 matrix products).
"""
import argparse
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

WIDTH, LAYERS, HEADS, FF, FRAMES, MOTION = 512, 8, 8, 2048, 36, 51


class Block(nn.Module):
    def __init__(self):
        super().__init__()
        self.qkv, self.out = nn.Linear(WIDTH, 3 * WIDTH), nn.Linear(WIDTH, WIDTH)
        self.linear1, self.linear2 = nn.Linear(WIDTH, FF), nn.Linear(FF, WIDTH)
        self.norm1, self.norm2, self.norm3 = (nn.LayerNorm(WIDTH) for _ in range(3))

    def forward(self, x, cross):
        b = x.shape[0]
        q, k, v = self.qkv(x).view(b, FRAMES, 3, HEADS, WIDTH // HEADS).permute(2, 0, 3, 1, 4)
        a = F.scaled_dot_product_attention(q, k, v).transpose(1, 2).reshape(b, FRAMES, WIDTH)
        x = self.norm1(x + self.out(a))
        x = self.norm2(x + cross)
        return self.norm3(x + self.linear2(F.gelu(self.linear1(x))))


class Step(nn.Module):
    def __init__(self):
        super().__init__()
        self.motion_proj = nn.Linear(MOTION, WIDTH)
        self.time1, self.time2 = nn.Linear(WIDTH, WIDTH), nn.Linear(WIDTH, WIDTH)
        self.blocks = nn.ModuleList(Block() for _ in range(LAYERS))
        self.head1, self.head2 = nn.Linear(WIDTH, WIDTH // 2), nn.Linear(WIDTH // 2, MOTION)

    def forward(self, motion, pe, frame, cross, scale, shift):
        h = self.motion_proj(motion) + self.time2(F.gelu(self.time1(pe))).unsqueeze(1) + frame
        for block, c in zip(self.blocks, cross):
            h = block(h, c)
        h = F.layer_norm(h, (WIDTH,)) * scale + shift
        return self.head2(F.gelu(self.head1(h)))


def flops(b):
    tokens = b * FRAMES
    per_token = MOTION * WIDTH + LAYERS * (4 * WIDTH * WIDTH + 2 * WIDTH * FF)
    per_token += WIDTH * WIDTH // 2 + WIDTH // 2 * MOTION
    return 2 * tokens * per_token + 2 * b * 2 * WIDTH * WIDTH


def run(b, mode, profile):
    torch.backends.cuda.matmul.allow_tf32 = mode == "tf32"
    net = Step().cuda().eval()
    act = torch.bfloat16 if mode == "pure_bf16" else torch.float32
    if mode == "bf16":
        for m in net.modules():
            if isinstance(m, nn.Linear):
                m.to(torch.bfloat16)
    elif mode == "pure_bf16":
        net.to(torch.bfloat16)
    low = torch.bfloat16 if mode in ("bf16", "pure_bf16") else torch.float32

    def rand(*shape, dtype=act):
        return torch.randn(*shape, device="cuda", dtype=dtype)

    args = (rand(b, FRAMES, MOTION), rand(b, WIDTH), rand(b, FRAMES, WIDTH),
            [rand(b, FRAMES, WIDTH, dtype=low) for _ in range(LAYERS)],
            rand(b, FRAMES, WIDTH, dtype=low), rand(b, FRAMES, WIDTH, dtype=low))
    autocast = torch.autocast("cuda", torch.bfloat16, enabled=mode == "bf16", cache_enabled=False)
    with torch.inference_mode(), autocast:
        side = torch.cuda.Stream()
        side.wait_stream(torch.cuda.current_stream())
        with torch.cuda.stream(side):
            for _ in range(3):
                net(*args)
        torch.cuda.current_stream().wait_stream(side)
        graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(graph):
            net(*args)
        replays = 1000 if b == 1 else 200
        graph.replay()
        torch.cuda.synchronize()
        t0 = time.perf_counter()
        for _ in range(replays):
            graph.replay()
        torch.cuda.synchronize()
        ms = (time.perf_counter() - t0) / replays * 1e3
        print(f"batch {b:4d} {mode:9s}: {ms:.3f} ms/step, {flops(b) / ms / 1e9:.0f} TFLOP/s")
        if profile:
            from torch.profiler import ProfilerActivity
            from torch.profiler import profile as torch_profile
            with torch_profile(activities=[ProfilerActivity.CUDA]) as p:
                for _ in range(20):
                    net(*args)
                torch.cuda.synchronize()
            print(p.key_averages().table(sort_by="cuda_time_total", row_limit=14,
                                         max_name_column_width=70))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batches", type=int, nargs="+", default=[1, 256])
    ap.add_argument("--modes", nargs="+", default=["fp32", "bf16", "pure_bf16", "tf32"])
    ap.add_argument("--profile", action="store_true", help="kernel table at batches above 1")
    a = ap.parse_args()
    print(torch.__version__, torch.cuda.get_device_name())
    for b in a.batches:
        for mode in a.modes:
            run(b, mode, a.profile and b > 1)


if __name__ == "__main__":
    main()
