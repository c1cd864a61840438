"""`ethead bench` on the CPU with its smallest settings: the JSON it prints has the fields
`ethead bench --help` and docs/performance.md document, echoes the options it was given, and
its speeds are positive, finite and ordered as the work they time is (DDIM 10 does a fifth of
DDIM 50's denoiser calls; DDPM, scaled to 500 steps, ten times DDIM 50's).

usage: bench_test.py <ethead> <source dir>
"""
import json
import math
import os
import subprocess
import sys

ethead, src = sys.argv[1], sys.argv[2]
cmd = [ethead, "bench", "--config", os.path.join(src, "tests/common/tiny_run.json"),
       "--device", "cpu", "--seconds", "2", "--utterances", "2", "--ddpm-steps", "2",
       "--threads", "1", "--quiet"]
r = subprocess.run(cmd, capture_output=True, text=True)
assert r.returncode == 0, r.stdout + r.stderr
out = json.loads(r.stdout)
print(json.dumps(out))

expected = {"device", "torch", "threads", "seconds", "bf16", "cuda_graphs", "overlap_windows",
            "features", "ddpm_fps_batch1", "ddpm_fps_batched", "utterances", "ddim50_fps_batch1",
            "ddim10_fps_batch1", "ddpm_scaled_from_steps"}
assert set(out) == expected, set(out) ^ expected  # peak_gpu_mib only on CUDA
assert out["device"] == "cpu", out
assert out["threads"] == 1 and out["seconds"] == 2 and out["utterances"] == 2, out
assert out["ddpm_scaled_from_steps"] == 2, out
assert out["bf16"] is False and out["cuda_graphs"] is False and out["overlap_windows"] is False
assert isinstance(out["torch"], str) and out["torch"][:1].isdigit(), out["torch"]
info = json.loads(subprocess.run([ethead, "info", "--json"], capture_output=True, text=True,
                                 check=True).stdout)
assert out["torch"] == info["torch_version"], (out["torch"], info["torch_version"])

tiny = json.load(open(os.path.join(src, "tests/common/tiny_run.json")))
f = out["features"]
assert set(f) == {"content", "emotion", "enhancement", "seconds_per_audio_second"}, f
assert (f["content"], f["emotion"]) == (tiny["model"]["features"]["content"],
                                        tiny["model"]["features"]["emotion"]), f
assert f["enhancement"] == tiny["model"]["features"].get("enhancement", "none"), f
s = f["seconds_per_audio_second"]
assert math.isfinite(s) and 0 < s < 1, s  # mel + prosody run faster than real time

fps = {k: out[k] for k in out if k.endswith("_fps_batch1") or k.endswith("_fps_batched")}
for k, v in fps.items():
    assert isinstance(v, float) and math.isfinite(v) and v > 0, (k, v)
assert out["ddim10_fps_batch1"] > out["ddim50_fps_batch1"] > out["ddpm_fps_batch1"], out

# Without --ddpm-steps every DDPM step is timed and nothing says it was scaled.
cmd2 = [ethead, "bench", "--config", os.path.join(src, "tests/common/tiny_run.json"),
        "--device", "cpu", "--seconds", "1", "--utterances", "3", "--threads", "1", "--quiet"]
r = subprocess.run(cmd2, capture_output=True, text=True)
assert r.returncode == 0, r.stdout + r.stderr
out2 = json.loads(r.stdout)
assert set(out2) == expected - {"ddpm_scaled_from_steps"}, set(out2) ^ expected
assert out2["seconds"] == 1 and out2["utterances"] == 3 and out2["threads"] == 1, out2
assert out2["ddim10_fps_batch1"] > out2["ddim50_fps_batch1"] > out2["ddpm_fps_batch1"] > 0, out2
print("bench_test: ok")
