"""bench/trace_summary.py on a hand-made Kineto trace: the GPU span and busy
time (overlapping kernels counted once), each kernel's time given to the
innermost user scope around its launch (also a launch from another thread),
the kinds of kernel, and the errors (no kernels, unreadable file).

usage: trace_summary_test.py <bench/trace_summary.py>
"""
import json
import os
import subprocess
import sys
import tempfile

tool = sys.argv[1]
MS = 1000.0  # trace times are microseconds


def x(cat, name, ts, dur, tid=1, corr=None):
    e = {"ph": "X", "cat": cat, "name": name, "ts": ts * MS, "dur": dur * MS, "tid": tid, "pid": 1}
    if corr is not None:
        e["args"] = {"correlation": corr}
    return e


EVENTS = [
    x("user_annotation", "step.backward", 0, 100),
    x("user_annotation", "mase.teacher", 100, 50),
    x("user_annotation", "mase.masking", 110, 15),  # nested in mase.teacher
    x("cuda_runtime", "cudaLaunchKernel", 10, 1, tid=2, corr=1),  # the autograd thread
    x("cuda_runtime", "cudaLaunchKernel", 120, 1, corr=2),
    x("cuda_runtime", "cudaLaunchKernel", 140, 1, corr=4),
    x("cuda_runtime", "cudaLaunchKernel", 200, 1, corr=3),  # outside every scope
    x("kernel", "nvjet_sm90_tst_192x192_64x4_2x1_v_bz_coopB_TNN", 20, 30, tid=7, corr=1),
    x("kernel", "void at::native::vectorized_elementwise_kernel<4, CUDAFunctor_add>", 40, 20,
      tid=7, corr=2),
    x("kernel", "void at::native::vectorized_layer_norm_kernel<float>", 145, 8, tid=7, corr=4),
    x("kernel", "flash_fwd_kernel", 210, 10, tid=7, corr=3),
    x("gpu_memcpy", "Memcpy DtoD", 300, 5, tid=7),  # no launch record
    x("cpu_op", "aten::mm", 11, 2),
]


def run(events, *extra):
    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "trace.json")
        with open(p, "w") as f:
            json.dump({"traceEvents": events}, f)
        r = subprocess.run([sys.executable, tool, p, *extra], capture_output=True, text=True)
        return r.returncode, r.stdout + r.stderr, p


def expect(text, line):
    if line not in text:
        sys.exit(f"expected {line!r} in:\n{text}")


rc, out, _ = run(EVENTS, "--steps", "1")
if rc != 0:
    sys.exit(f"exit {rc}:\n{out}")
# Span 20 -> 305 ms; busy [20, 60] + [145, 153] + [210, 220] + [300, 305] = 63 ms.
expect(out, "span of the GPU work: 285.0 ms a step; GPU busy 63.0 ms (22 %)")
expect(out, "kernels: 4 a step, mean 17000.0 us")
expect(out, "| step.backward | 100.0 | 30.0 | 41.1 % |")
expect(out, "| mase.masking | 15.0 | 20.0 | 27.4 % |")
expect(out, "| mase.teacher | 50.0 | 8.0 | 11.0 % |")
expect(out, "| (outside any scope) | 0.0 | 10.0 | 13.7 % |")
expect(out, "| (no launch record) | 0.0 | 5.0 | 6.8 % |")
expect(out, "| matrix products | 30.0 | 41.1 % |")
expect(out, "| element-wise | 20.0 | 27.4 % |")
expect(out, "| attention | 10.0 | 13.7 % |")
expect(out, "| normalisation | 8.0 | 11.0 % |")
expect(out, "| gpu_memcpy | 5.0 | 6.8 % |")
# Two steps halve every per-step figure.
rc, out, _ = run(EVENTS, "--steps", "2")
expect(out, "span of the GPU work: 142.5 ms a step; GPU busy 31.5 ms (22 %)")
expect(out, "| step.backward | 50.0 | 15.0 | 41.1 % |")

rc, out, p = run([e for e in EVENTS if e["cat"] not in ("kernel", "gpu_memcpy")])
if rc == 0 or "no GPU kernels" not in out or p not in out:
    sys.exit(f"a trace without kernels: expected an error naming it, got {rc}:\n{out}")
r = subprocess.run([sys.executable, tool, "/nonexistent/trace.json"], capture_output=True, text=True)
if r.returncode == 0 or "/nonexistent/trace.json" not in r.stderr:
    sys.exit(f"a missing file: expected an error naming it, got {r.returncode}: {r.stderr}")
print("trace_summary: all checks passed")
