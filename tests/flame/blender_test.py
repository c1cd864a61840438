"""`ethead export` as Blender (Debian 12's blender, headless) plays it: a
sequence whose expression coefficients are drawn from N(0, 0.8^2), with jaw
and head rotations, exported as .glb, .gltf and OBJ + PC2, imported with the
settings docs/gltf.md gives (scripts/blender_import.py; the Mesh Cache
modifier at its defaults), evaluated by Blender at every frame and compared
with `ethead export --format npy` (Blender's Z-up turned back to glTF's Y-up:
(x, y, z) -> (x, z, -y)). Every frame within 1e-5 m, the scene at the file's
fps with the sequence's frame range, every shape key's slider range [0, 1].

usage: blender_test.py <ethead> <source dir>
"""
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

ethead, src = sys.argv[1], sys.argv[2]
blender = shutil.which("blender")
if blender is None:
    print("blender_test: skipped (no blender; scripts/setup.sh installs Debian's)")
    sys.exit(0)
tmp = tempfile.mkdtemp(prefix="ethead-blender-")


def run(*args, env=None):
    r = subprocess.run(args, capture_output=True, text=True, env=env)
    assert r.returncode == 0, f"{' '.join(args)}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout


def in_blender(*args):
    env = dict(os.environ, ETHEAD_SOURCE_DIR=src)
    out = run(blender, "-b", "--factory-startup", "--python-exit-code", "1", "--python",
              os.path.join(src, "tests/flame/blender_eval.py"), "--", *args, env=env)
    return json.loads([l for l in out.splitlines() if l.startswith("{")][-1])


try:
    T = 40
    rng = np.random.default_rng(7)
    t = np.arange(T) / 25.0
    seq = os.path.join(tmp, "seq.npz")
    np.savez(seq, exp=rng.normal(0, 0.8, (T, 50)).astype(np.float32),
             jaw=np.stack([0.15 + 0.1 * np.sin(2 * np.pi * 3 * t), 0.02 * np.cos(t),
                           0.01 * t], -1).astype(np.float32),
             neck=np.stack([0.2 * np.sin(2 * np.pi * t), -0.3 * np.sin(np.pi * t),
                            0.1 * np.cos(2 * np.pi * t)], -1).astype(np.float32),
             shape=rng.normal(0, 1, 100).astype(np.float32), fps=np.float64(25))
    run(ethead, "flame-synth", "--output", os.path.join(tmp, "flame"), "--seed", "0")
    model = os.path.join(tmp, "flame", "model.npz")

    def export(out, *extra):
        run(ethead, "export", "--flame", model, "--input", seq, "--output",
            os.path.join(tmp, out), "--quiet", *extra)

    export("ref.npy")
    export("seq.glb")
    export("seq.gltf")
    export("objs", "--format", "obj")
    export("seq.pc2")
    ref = np.load(os.path.join(tmp, "ref.npy")).astype(np.float64)

    def y_up(b):
        return np.stack([b[..., 0], b[..., 2], -b[..., 1]], -1)

    lines = []
    for name in ("seq.glb", "seq.gltf"):
        out = os.path.join(tmp, name + ".npy")
        info = in_blender("gltf", os.path.join(tmp, name), out)
        got = y_up(np.load(out))
        assert got.shape == ref.shape, (name, got.shape, ref.shape)
        err = np.abs(got - ref).max(axis=(1, 2))
        assert err.max() < 1e-5, f"{name}: frames off by up to {err.max():.3e} m: {err}"
        assert info["fps"] == 25 and (info["frame_start"], info["frame_end"]) == (0, T - 1), info
        assert info["slider_ranges"] == [[0.0, 1.0]], info["slider_ranges"]
        lines.append(f"{name} {err.max():.1e} m over {T} frames ({info['shape_keys']} shape keys)")
    out = os.path.join(tmp, "pc2.npy")
    in_blender("pc2", os.path.join(tmp, "objs", "frame_000000.obj"), os.path.join(tmp, "seq.pc2"),
               out)
    got = y_up(np.load(out))
    err = np.abs(got - ref).max(axis=(1, 2))
    assert got.shape == ref.shape and err.max() < 1e-5, f"pc2: {err.max():.3e} m"
    lines.append(f"OBJ + PC2 {err.max():.1e} m")
    print("blender_test: ok (" + "; ".join(lines) + ")")
finally:
    shutil.rmtree(tmp, ignore_errors=True)
