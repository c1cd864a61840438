#!/usr/bin/env python3
"""Converts the official FLAME 2020 files into the .npz files ethead reads.

The FLAME model (generic_model.pkl, from https://flame.is.tue.mpg.de, licensed:
never shipped with ethead) is a Python 2 pickle holding numpy arrays, chumpy
arrays (shapedirs, posedirs, ...) and a scipy.sparse J_regressor. This script
reads it with numpy only: a custom Unpickler maps every chumpy class to a
stand-in that keeps the object's pickled state (its array `x`, or a computed
`r` where one was stored) and every scipy.sparse matrix to a stand-in that is
densified with numpy, so neither chumpy nor scipy need be installed.

usage:
  convert_flame.py --model generic_model.pkl [--masks FLAME_masks.pkl] --output <folder>
writes <folder>/model.npz (v_template, shapedirs, posedirs, J_regressor, weights,
kintree_table, f) and, with --masks, <folder>/regions.npz (one int64 index array per
region: lips, eye_region, forehead, nose, ...).
"""
import argparse
import os
import pickle
import sys
import tempfile

import numpy as np

NUM_VERTICES = 5023
NUM_JOINTS = 5


class ConversionError(Exception):
    pass


class ChumpyStandIn:
    """Whatever chumpy class was pickled; keeps its state dictionary."""

    chumpy_class = "chumpy.ch.Ch"

    def __init__(self, *args, **kwargs):
        self.state = {}

    def __setstate__(self, state):
        if isinstance(state, tuple) and len(state) == 2:  # (dict, slots)
            state = {**(state[0] or {}), **(state[1] or {})}
        self.state = state if isinstance(state, dict) else {"x": state}


class SparseStandIn:
    """A pickled scipy.sparse matrix (csc, csr or coo), densified with numpy."""

    sparse_class = "csc_matrix"

    def __init__(self, *args, **kwargs):
        self.state = {}

    def __setstate__(self, state):
        self.state = state if isinstance(state, dict) else {}

    def dense(self):
        s = self.state
        shape = tuple(s.get("_shape", s.get("shape", ())))
        if len(shape) != 2:
            raise ConversionError(f"sparse matrix ({self.sparse_class}) without a 2-D shape")
        out = np.zeros(shape, dtype=np.float64)
        kind = self.sparse_class[:3]
        if kind in ("csc", "csr"):
            data, indices, indptr = (np.asarray(s[k]) for k in ("data", "indices", "indptr"))
            for major in range(len(indptr) - 1):
                lo, hi = indptr[major], indptr[major + 1]
                if kind == "csc":
                    out[indices[lo:hi], major] += data[lo:hi]
                else:
                    out[major, indices[lo:hi]] += data[lo:hi]
        elif kind == "coo":
            np.add.at(out, (np.asarray(s["row"]), np.asarray(s["col"])), np.asarray(s["data"]))
        else:
            raise ConversionError(f"unsupported sparse matrix class {self.sparse_class}")
        return out


class FlameUnpickler(pickle.Unpickler):
    """Resolves numpy normally, chumpy and scipy.sparse to stand-ins, and
    refuses anything else (a pickle can name arbitrary callables)."""

    def find_class(self, module, name):
        if module == "chumpy" or module.startswith("chumpy."):
            return type(name, (ChumpyStandIn,), {"chumpy_class": f"{module}.{name}"})
        if module.startswith("scipy.sparse"):
            return type(name, (SparseStandIn,), {"sparse_class": name})
        if module == "numpy" or module.startswith("numpy."):
            return super().find_class(module, name)
        if (module, name) in {("copy_reg", "_reconstructor"), ("copyreg", "_reconstructor"),
                              ("__builtin__", "object"), ("builtins", "object"),
                              ("copyreg", "__newobj__"), ("collections", "OrderedDict"),
                              ("builtins", "set"), ("__builtin__", "set"),
                              ("_codecs", "encode")}:
            return super().find_class(module, name)
        raise ConversionError(f"unexpected class {module}.{name} in the pickle")


def load_pickle(path):
    with open(path, "rb") as f:
        try:
            return FlameUnpickler(f, encoding="latin1").load()
        except ConversionError as e:
            raise ConversionError(f"{path}: {e}") from None
        except (pickle.UnpicklingError, EOFError, AttributeError, ValueError) as e:
            raise ConversionError(f"{path}: not a readable pickle: {e}") from None


def to_array(value, what):
    """ndarray, chumpy stand-in or sparse stand-in -> ndarray."""
    seen = 0
    while isinstance(value, ChumpyStandIn):
        seen += 1
        if seen > 16:
            raise ConversionError(f"{what}: chumpy objects nest too deeply")
        state = value.state
        if "x" in state:
            value = state["x"]
        elif "r" in state:
            value = state["r"]
        else:
            raise ConversionError(
                f"{what}: a {value.chumpy_class} object without a stored array (state keys: "
                f"{sorted(state)}); only plain chumpy arrays can be converted without chumpy")
    if isinstance(value, SparseStandIn):
        return value.dense()
    if isinstance(value, (list, tuple)):
        value = np.array(value)
    if not isinstance(value, np.ndarray):
        raise ConversionError(f"{what}: expected an array, got {type(value).__name__}")
    return value


def check_shape(name, arr, *allowed):
    if arr.shape not in allowed:
        want = " or ".join(str(a) for a in allowed)
        raise ConversionError(f"'{name}' has shape {arr.shape}, expected {want}")


def convert_model(path):
    data = load_pickle(path)
    if not isinstance(data, dict):
        raise ConversionError(f"{path}: expected a dictionary of arrays, got {type(data).__name__}")
    out = {}
    for key in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights",
                "kintree_table", "f"):
        if key not in data:
            raise ConversionError(f"{path}: the model has no '{key}' (keys: {sorted(data)})")
        out[key] = to_array(data[key], f"{path}: '{key}'")
    v = NUM_VERTICES
    try:
        check_shape("v_template", out["v_template"], (v, 3))
        if out["shapedirs"].ndim != 3 or out["shapedirs"].shape[:2] != (v, 3) \
                or out["shapedirs"].shape[2] < 350:
            raise ConversionError(f"'shapedirs' has shape {out['shapedirs'].shape}, expected "
                                  f"({v}, 3, 400)")
        check_shape("posedirs", out["posedirs"], (v, 3, 36), (v * 3, 36))
        check_shape("J_regressor", out["J_regressor"], (NUM_JOINTS, v))
        check_shape("weights", out["weights"], (v, NUM_JOINTS))
        check_shape("kintree_table", out["kintree_table"], (2, NUM_JOINTS))
        if out["f"].ndim != 2 or out["f"].shape[1] != 3:
            raise ConversionError(f"'f' has shape {out['f'].shape}, expected (F, 3)")
    except ConversionError as e:
        raise ConversionError(f"{path}: {e}") from None
    for key in ("v_template", "shapedirs", "posedirs", "J_regressor", "weights"):
        out[key] = np.ascontiguousarray(out[key], dtype=np.float64)
        if not np.isfinite(out[key]).all():
            raise ConversionError(f"{path}: '{key}' contains NaN or infinite values")
    out["posedirs"] = out["posedirs"].reshape(v, 3, 36)
    f = out["f"].astype(np.int64)
    if f.min() < 0 or f.max() >= v:
        raise ConversionError(f"{path}: 'f' has vertex indices in [{f.min()}, {f.max()}], "
                              f"outside [0, {v})")
    out["f"] = f
    kt = out["kintree_table"].astype(np.int64)
    kt[0, 0] = -1  # stored as 2^32 - 1 (uint32) in the original
    out["kintree_table"] = kt
    return out


def convert_masks(path):
    data = load_pickle(path)
    if not isinstance(data, dict) or not data:
        raise ConversionError(f"{path}: expected a dictionary of vertex index arrays")
    out = {}
    for name, value in data.items():
        arr = np.asarray(to_array(value, f"{path}: region '{name}'"))
        if arr.dtype == bool and arr.shape == (NUM_VERTICES,):
            arr = np.nonzero(arr)[0]
        if arr.ndim != 1 or not np.issubdtype(arr.dtype, np.integer):
            raise ConversionError(f"{path}: region '{name}' is not a 1-D list of vertex indices "
                                  f"(shape {arr.shape}, dtype {arr.dtype})")
        if arr.size and (arr.min() < 0 or arr.max() >= NUM_VERTICES):
            raise ConversionError(f"{path}: region '{name}' has vertex indices in "
                                  f"[{arr.min()}, {arr.max()}], outside [0, {NUM_VERTICES})")
        out[str(name)] = arr.astype(np.int64)
    return out


def save_npz_atomic(path, arrays):
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npz")
    os.close(fd)
    try:
        np.savez_compressed(tmp, **arrays)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", required=True, help="FLAME generic_model.pkl")
    parser.add_argument("--masks", help="FLAME_masks.pkl (optional)")
    parser.add_argument("--output", required=True, help="folder for model.npz and regions.npz")
    args = parser.parse_args(argv)
    try:
        model = convert_model(args.model)
        regions = convert_masks(args.masks) if args.masks else None
    except (ConversionError, OSError) as e:
        print(f"convert_flame.py: error: {e}", file=sys.stderr)
        return 1
    save_npz_atomic(os.path.join(args.output, "model.npz"), model)
    print(f"wrote {os.path.join(args.output, 'model.npz')}: "
          + ", ".join(f"{k} {v.shape}" for k, v in model.items()))
    if regions is not None:
        save_npz_atomic(os.path.join(args.output, "regions.npz"), regions)
        print(f"wrote {os.path.join(args.output, 'regions.npz')}: "
              + ", ".join(f"{k} ({len(v)})" for k, v in sorted(regions.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
