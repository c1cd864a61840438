"""Test of scripts/convert_flame.py on a pickle built the way the official
generic_model.pkl is: chumpy arrays (a class named chumpy.ch.Ch in a fake
module, pickled with its state dict holding `x`), a scipy.sparse.csc_matrix
J_regressor, uint32 faces and kintree_table with 2^32-1 for the root, plus
the extra keys the original carries. The converter runs with chumpy and scipy
made unimportable, so it needs numpy only. The converted model must give the
same meshes through `ethead export` as the model it was made from.

usage: convert_flame_test.py <convert_flame.py> <ethead>
"""
import os
import pickle
import subprocess
import sys
import tempfile
import types

import numpy as np
import scipy.sparse


def fake_chumpy():
    chumpy = types.ModuleType("chumpy")
    ch = types.ModuleType("chumpy.ch")
    ch_ops = types.ModuleType("chumpy.ch_ops")

    class Ch:
        def __init__(self, x):
            self.x = x
            self._dirty_vars = set()
            self._itr = None
            self._depends_on_deps = {}

        def __getstate__(self):  # as chumpy: the dict without its caches
            return dict(self.__dict__)

    class add(Ch):  # a derived chumpy expression: no array of its own
        def __init__(self, a, b):
            self.a, self.b = a, b
            self._dirty_vars = set()

    Ch.__module__, Ch.__qualname__ = "chumpy.ch", "Ch"
    add.__module__, add.__qualname__ = "chumpy.ch_ops", "add"
    ch.Ch, ch_ops.add, chumpy.ch, chumpy.ch_ops = Ch, add, ch, ch_ops
    sys.modules.update({"chumpy": chumpy, "chumpy.ch": ch, "chumpy.ch_ops": ch_ops})
    return Ch, add


def run(cmd, env=None):
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    return p.returncode, p.stdout + p.stderr


def main():
    converter, ethead = sys.argv[1], sys.argv[2]
    Ch, add = fake_chumpy()
    failures = []

    def check(cond, what):
        print(("ok   " if cond else "FAIL ") + what)
        if not cond:
            failures.append(what)

    with tempfile.TemporaryDirectory() as tmp:
        rc, log = run([ethead, "flame-synth", "--output", os.path.join(tmp, "synth")])
        assert rc == 0, log
        synth = dict(np.load(os.path.join(tmp, "synth", "model.npz")))
        regions = dict(np.load(os.path.join(tmp, "synth", "regions.npz")))

        kintree = synth["kintree_table"].copy()
        kintree[0, 0] = 4294967295
        original = {
            "v_template": Ch(synth["v_template"]),
            "shapedirs": Ch(synth["shapedirs"]),
            "posedirs": Ch(synth["posedirs"]),
            "J_regressor": scipy.sparse.csc_matrix(synth["J_regressor"]),
            "weights": Ch(synth["weights"]),
            "kintree_table": kintree.astype(np.uint32),
            "f": synth["f"].astype(np.uint32),
            "J": synth["J_regressor"] @ synth["v_template"],
            "bs_style": "lbs",
            "bs_type": "lrotmin",
            "weights_prior": Ch(synth["weights"]),
            "J_regressor_prior": scipy.sparse.csc_matrix(synth["J_regressor"]),
        }
        masks = {k: (v.astype(np.uint32) if k == "nose" else v) for k, v in regions.items()}

        def dump(name, obj):
            path = os.path.join(tmp, name)
            with open(path, "wb") as f:
                pickle.dump(obj, f, protocol=2)
            return path

        model_pkl = dump("generic_model.pkl", original)
        masks_pkl = dump("FLAME_masks.pkl", masks)

        # Neither chumpy nor scipy can be imported by the converter.
        poison = os.path.join(tmp, "poison")
        for mod in ("chumpy", "scipy"):
            os.makedirs(os.path.join(poison, mod))
            with open(os.path.join(poison, mod, "__init__.py"), "w") as f:
                f.write(f"raise ImportError('{mod} must not be needed')\n")
        env = dict(os.environ, PYTHONPATH=poison)
        out = os.path.join(tmp, "converted")
        rc, log = run([sys.executable, converter, "--model", model_pkl, "--masks", masks_pkl,
                       "--output", out], env)
        check(rc == 0, "converter succeeds without chumpy and scipy: " + log.strip()[-300:])
        conv = dict(np.load(os.path.join(out, "model.npz")))
        for key in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights", "f"):
            check(np.array_equal(conv[key], synth[key]), f"{key} survives the conversion")
        check(conv["kintree_table"][0, 0] == -1 and conv["kintree_table"].dtype == np.int64,
              "root parent becomes -1 (int64)")
        conv_regions = dict(np.load(os.path.join(out, "regions.npz")))
        check(sorted(conv_regions) == sorted(regions), "all regions converted")
        check(all(np.array_equal(conv_regions[k], regions[k]) for k in regions),
              "region indices unchanged")
        check(all(v.dtype == np.int64 for v in conv_regions.values()), "regions are int64")

        # The converted model gives the same meshes as the one it came from.
        rng = np.random.default_rng(0)
        t = 3
        np.savez(os.path.join(tmp, "seq.npz"), exp=rng.normal(size=(t, 50)).astype(np.float32),
                 jaw=(rng.normal(size=(t, 3)) * 0.2).astype(np.float32),
                 neck=(rng.normal(size=(t, 3)) * 0.2).astype(np.float32),
                 shape=rng.normal(size=100).astype(np.float32), fps=np.float64(25))
        verts = []
        for src in (os.path.join(tmp, "synth", "model.npz"), os.path.join(out, "model.npz")):
            dst = os.path.join(tmp, f"v{len(verts)}.npy")
            rc, log = run([ethead, "export", "--flame", src, "--input",
                           os.path.join(tmp, "seq.npz"), "--output", dst, "--quiet"])
            check(rc == 0, "ethead export loads " + src + " " + log.strip()[-200:])
            verts.append(np.load(dst) if rc == 0 else None)
        check(verts[1] is not None and np.array_equal(verts[0], verts[1]),
              "converted model skins like the original")

        # Errors name the file and the problem.
        def expect_error(name, obj, needle, masks_obj=None):
            pkl = dump(name, obj)
            argv = [sys.executable, converter, "--model", pkl, "--output", os.path.join(tmp, "e")]
            if masks_obj is not None:
                argv[3] = model_pkl
                argv += ["--masks", dump("m_" + name, masks_obj)]
            rc, log = run(argv, env)
            check(rc == 1 and needle in log and ("m_" + name if masks_obj is not None else name)
                  in log, f"{name}: error mentions {needle!r}: {log.strip()[-300:]}")

        missing = dict(original)
        del missing["posedirs"]
        expect_error("missing.pkl", missing, "no 'posedirs'")
        wrong = dict(original, weights=Ch(synth["weights"][:, :4]))
        expect_error("wrong.pkl", wrong, "'weights' has shape (5023, 4)")
        badf = dict(original, f=np.full((9976, 3), 6000, dtype=np.uint32))
        expect_error("badf.pkl", badf, "outside [0, 5023)")
        derived = dict(original, shapedirs=add(Ch(synth["shapedirs"]), Ch(synth["shapedirs"])))
        expect_error("derived.pkl", derived, "chumpy.ch_ops.add object without a stored array")
        expect_error("badmask.pkl", None, "region 'lips' has vertex indices",
                     masks_obj=dict(masks, lips=np.array([0, 1, 9999])))

    if failures:
        print(f"{len(failures)} check(s) failed")
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
