"""Where the GPU time of a profiled run goes, from a Kineto Chrome trace.

    python3 bench/trace_summary.py trace.json [--steps 2] [--top 20]

The trace is what `bench/mase_bench --profile` (or torch.profiler's
export_chrome_trace) writes. Printed, as Markdown:
- the span from the first kernel's start to the last kernel's end, the GPU's busy
  time in it (the union of kernel, copy and set intervals) and the kernel count;
- per user scope (RECORD_USER_SCOPE / torch.profiler.record_function): its CPU
  wall time and the GPU time of the kernels launched inside it (a launch belongs
  to the innermost scope around it in time, whichever thread it came from: the
  autograd engine launches the backward's kernels from its own thread while the
  caller waits in the "step.backward" scope);
- the GPU time per kind of kernel (matrix products, attention, normalisation,
  element-wise, reductions, ...) and the kernels that take the most time.
Times are per step: totals divided by --steps.
Standard library only.
"""
import argparse
import bisect
import json
import re
import sys

KINDS = [  # first match wins; patterns on the kernel's name
    ("attention", r"flash|fmha|attention|_attn|cutlass.*Kernel.*Attention"),
    ("matrix products", r"gemm|nvjet|cutlass|xmma|cublas|sm90_|sm80_|wgmma"),
    ("convolution", r"conv|cudnn|implicit_convolve"),
    ("normalisation", r"layer_norm|LayerNorm|batch_norm|_norm_"),
    ("softmax", r"softmax|Softmax"),
    ("optimizer (multi-tensor)", r"multi_tensor_apply|foreach|fused_adam"),
    ("reductions", r"reduce|Reduce|norm_kernel|sum_kernel|argmax|topk|sort|scan|radix"),
    ("element-wise", r"elementwise|vectorized|unrolled|Elementwise|pointwise|where|fill|copy"),
    ("index / gather", r"index|gather|scatter|embedding"),
    ("random", r"rand|philox|multinomial|bernoulli|distribution"),
]
GPU_CATS = {"kernel", "gpu_memcpy", "gpu_memset"}


def kind(name):
    for label, pattern in KINDS:
        if re.search(pattern, name):
            return label
    return "other"


def union_us(intervals):
    total, end = 0.0, None
    for start, stop in sorted(intervals):
        if end is None or start > end:
            total += stop - start
            end = stop
        elif stop > end:
            total += stop - end
            end = stop
    return total


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("trace")
    ap.add_argument("--steps", type=int, default=2, help="profiled steps (default 2)")
    ap.add_argument("--top", type=int, default=20, help="kernels listed (default 20)")
    a = ap.parse_args(argv)
    try:
        with open(a.trace) as f:
            data = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"trace_summary: {a.trace}: {e}")
    events = data["traceEvents"] if isinstance(data, dict) else data
    xs = [e for e in events if e.get("ph") == "X" and "dur" in e]
    gpu = [e for e in xs if e.get("cat") in GPU_CATS]
    if not gpu:
        sys.exit(f"trace_summary: {a.trace}: no GPU kernels in the trace (a CPU run?)")
    n = max(a.steps, 1)
    launches = {}
    for e in xs:
        if e.get("cat") in ("cuda_runtime", "cuda_driver"):
            c = e.get("args", {}).get("correlation")
            if c is not None:
                launches[c] = float(e["ts"])
    scopes = sorted((float(e["ts"]), float(e["ts"]) + float(e["dur"]), e["name"])
                    for e in xs if e.get("cat") == "user_annotation")
    starts = [s[0] for s in scopes]

    def scope_of(ts):
        best = None
        for i in range(bisect.bisect_right(starts, ts) - 1, -1, -1):
            s0, s1, name = scopes[i]
            if s0 <= ts <= s1 and (best is None or s1 - s0 < best[1] - best[0]):
                best = scopes[i]
        return best[2] if best else "(outside any scope)"

    first = min(float(e["ts"]) for e in gpu)
    last = max(float(e["ts"]) + float(e["dur"]) for e in gpu)
    busy = union_us([(float(e["ts"]), float(e["ts"]) + float(e["dur"])) for e in gpu])
    kernels = [e for e in gpu if e.get("cat") == "kernel"]
    print(f"trace {a.trace}: {n} step(s)\n")
    print(f"- span of the GPU work: {(last - first) / 1e3 / n:.1f} ms a step; GPU busy "
          f"{busy / 1e3 / n:.1f} ms ({100 * busy / (last - first):.0f} %)")
    print(f"- kernels: {len(kernels) / n:.0f} a step, mean {sum(e['dur'] for e in kernels) / max(len(kernels), 1):.1f} us")

    per_scope, per_kind, per_name = {}, {}, {}
    for e in gpu:
        d = float(e["dur"])
        c = e.get("args", {}).get("correlation")
        sc = scope_of(launches[c]) if c in launches else "(no launch record)"
        per_scope[sc] = per_scope.get(sc, 0.0) + d
        k = kind(e["name"]) if e.get("cat") == "kernel" else e["cat"]
        per_kind[k] = per_kind.get(k, 0.0) + d
        cnt, tot = per_name.get(e["name"], (0, 0.0))
        per_name[e["name"]] = (cnt + 1, tot + d)
    cpu_scope = {}
    for s0, s1, name in scopes:
        cpu_scope[name] = cpu_scope.get(name, 0.0) + (s1 - s0)
    total_gpu = sum(per_scope.values())

    print("\n| scope | CPU wall (ms) | GPU kernels (ms) | share of GPU time |")
    print("| --- | ---: | ---: | ---: |")
    for name in sorted(set(per_scope) | set(cpu_scope), key=lambda k: -per_scope.get(k, 0)):
        print(f"| {name} | {cpu_scope.get(name, 0) / 1e3 / n:.1f} | "
              f"{per_scope.get(name, 0) / 1e3 / n:.1f} | {100 * per_scope.get(name, 0) / total_gpu:.1f} % |")
    print("\n| kind of kernel | GPU (ms) | share |")
    print("| --- | ---: | ---: |")
    for k, d in sorted(per_kind.items(), key=lambda kv: -kv[1]):
        print(f"| {k} | {d / 1e3 / n:.1f} | {100 * d / total_gpu:.1f} % |")
    print(f"\n| kernel (top {a.top}) | calls a step | GPU (ms) | mean (us) |")
    print("| --- | ---: | ---: | ---: |")
    for name, (cnt, tot) in sorted(per_name.items(), key=lambda kv: -kv[1][1])[: a.top]:
        short = name if len(name) <= 100 else name[:97] + "..."
        print(f"| `{short}` | {cnt / n:.0f} | {tot / 1e3 / n:.2f} | {tot / cnt:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
