#!/usr/bin/python3
"""Writes the seed corpora of the fuzz targets into fuzz/corpus/<target>/.

Run with /usr/bin/python3 (numpy, soundfile): scripts/fuzz_seeds.py [root]
Every seed is small (a few KB at most) and made by the independent writers
numpy and libsndfile (through soundfile), or spelled out byte by byte where
the format is simple (safetensors), so the fuzzers start from files the
readers must accept. Files are named seed-*; inputs the fuzzers found that
once crashed a reader are kept beside them as crash-* (docs/fuzzing.md).
"""
import io
import json
import os
import struct
import sys
import zipfile

import numpy as np
import soundfile as sf

ROOT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "fuzz", "corpus")
SEP = b"\n#ETHEAD-FILE#\n"  # fuzz_checkpoint.cc: one checkpoint file per part


def put(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "seed-" + name), "wb") as f:
        f.write(data)


def npy(a, **kw):
    b = io.BytesIO()
    np.lib.format.write_array(b, a, **kw)
    return b.getvalue()


def npz(arrays, compress):
    b = io.BytesIO()
    (np.savez_compressed if compress else np.savez)(b, **arrays)
    return b.getvalue()


def safetensors(tensors, metadata=None):
    names = {"float32": "F32", "float64": "F64", "float16": "F16", "int64": "I64",
             "int32": "I32", "int16": "I16", "int8": "I8", "uint8": "U8", "bool": "BOOL"}
    header, blob = {}, b""
    if metadata:
        header["__metadata__"] = metadata
    for k in sorted(tensors):
        a = np.ascontiguousarray(tensors[k])
        raw = a.astype(a.dtype.newbyteorder("<")).tobytes()
        header[k] = {"dtype": names[a.dtype.name], "shape": list(a.shape),
                     "data_offsets": [len(blob), len(blob) + len(raw)]}
        blob += raw
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * (-len(h) % 8)
    return struct.pack("<Q", len(h)) + h + blob


def wav_seeds():
    rng = np.random.default_rng(0)
    x = (0.3 * np.sin(np.arange(400) * 0.05)).astype(np.float32)
    for name, rate, ch, sub, fmt in [("pcm16-16k.wav", 16000, 1, "PCM_16", "WAV"),
                                     ("pcm8-8k-stereo.wav", 8000, 2, "PCM_U8", "WAV"),
                                     ("float-44k.wav", 44100, 1, "FLOAT", "WAV"),
                                     ("pcm24-48k-3ch.wav", 48000, 3, "PCM_24", "WAV"),
                                     ("ulaw-8k.wav", 8000, 1, "ULAW", "WAV"),
                                     ("pcm16-22k.aiff", 22050, 1, "PCM_16", "AIFF"),
                                     ("pcm16-16k.flac", 16000, 1, "PCM_16", "FLAC")]:
        sig = np.stack([x[:200] * (c + 1) / ch for c in range(ch)], axis=1)
        b = io.BytesIO()
        sf.write(b, sig, rate, subtype=sub, format=fmt)
        put("wav", name, b.getvalue())
    b = io.BytesIO()
    sf.write(b, rng.uniform(-1, 1, 64).astype(np.float32), 1000, subtype="PCM_16", format="WAV")
    put("wav", "truncated.wav", b.getvalue()[:-20])


def npy_seeds():
    a = np.arange(6, dtype=np.float32).reshape(2, 3)
    for name, arr, kw in [("f4.npy", a, {}),
                          ("f8-fortran.npy", np.asfortranarray(a.astype(np.float64)), {}),
                          ("i2-big.npy", a.astype(">i2"), {}),
                          ("u2.npy", a.astype(np.uint16), {}),
                          ("u4.npy", a.astype(np.uint32), {}),
                          ("u8.npy", a.astype(np.uint64), {}),
                          ("i8.npy", a.astype(np.int64), {}),
                          ("u1.npy", a.astype(np.uint8), {}),
                          ("bool.npy", a > 2, {}),
                          ("f2.npy", a.astype(np.float16), {}),
                          ("scalar.npy", np.float64(2.5), {}),
                          ("empty.npy", np.zeros((0, 5), np.float32), {}),
                          ("v2.npy", a, {"version": (2, 0)})]:
        put("npy", name, npy(np.asarray(arr), **kw))


def npz_seeds():
    arrays = {"exp": np.ones((3, 4), np.float32), "n": np.arange(5, dtype=np.int32)}
    put("npz", "stored.npz", npz(arrays, False))
    put("npz", "deflated.npz", npz(arrays, True))
    put("npz", "one.npz", npz({"x": np.float64(1.0)}, True))


def sequence_seeds():
    T = 3
    seq = {"exp": np.full((T, 50), 0.1, np.float32), "jaw": np.zeros((T, 3), np.float32),
           "neck": np.zeros((T, 3), np.float32), "shape": np.zeros(100, np.float32),
           "fps": np.float64(25.0)}
    put("sequence", "clip.npz", npz(seq, True))
    put("sequence", "clip-stored-shape2d.npz",
        npz(dict(seq, shape=np.zeros((1, 100), np.float32)), False))
    put("sequence", "clip-f8.npz", npz({k: np.asarray(v, np.float64) for k, v in seq.items()},
                                       True))


def flame_arrays():
    V, J = 5023, 5
    grid = np.linspace(-0.1, 0.1, V, dtype=np.float32)
    weights = np.zeros((V, J), np.float32)
    weights[:, 0] = 1.0
    jreg = np.zeros((J, V), np.float32)
    jreg[np.arange(J), np.arange(J)] = 1.0
    return {"v_template": np.stack([grid, grid[::-1], grid * 0.5], axis=1),
            "shapedirs": np.zeros((V, 3, 350), np.float32),
            "posedirs": np.zeros((V, 3, 36), np.float32),
            "J_regressor": jreg, "weights": weights,
            "kintree_table": np.array([[-1, 0, 1, 1, 1], [0, 1, 2, 3, 4]], np.int64),
            "f": np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6]], np.uint32)}


def flame_seeds():
    a = flame_arrays()
    put("flame_model", "model.npz", npz(a, True))
    b = dict(a, posedirs=np.zeros((36, 5023 * 3), np.float32),
             kintree_table=np.array([[2**32 - 1, 0, 1, 1, 1], [0, 1, 2, 3, 4]], np.uint32))
    put("flame_model", "model-smplx-posedirs.npz", npz(b, True))


def safetensors_seeds():
    t = {"a.weight": np.arange(6, dtype=np.float32).reshape(2, 3),
         "b": np.arange(4, dtype=np.int64), "c": np.ones((2, 2), np.float16),
         "d": np.array([True, False]), "e": np.zeros((0, 3), np.float32)}
    put("safetensors", "mixed.safetensors", safetensors(t, {"format": "pt"}))
    put("safetensors", "empty.safetensors", safetensors({}))
    put("safetensors", "scalar.safetensors", safetensors({"s": np.float64(3.0)}))


def config_seeds():
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    with open(os.path.join(root, "configs", "features.json"), "rb") as f:
        features = f.read()
    put("config", "features.json", features)
    put("config", "partial.json", b'{"mel": {"n_mels": 80, "norm": "slaney"}}')
    put("config", "sets.txt", b'{}\n--set mel.hop_length=320\n--set f0.min_hz=75.5'
                              b'\n--set mel.window=hamming\n--set saliency.stats_file=null')
    put("config", "empty.json", b"{}")


def checkpoint_seeds():
    model = safetensors({"face.w": np.ones((2, 2), np.float32),
                         "stats.mean": np.zeros(3, np.float32)}, {"format": "pt"})
    opt = safetensors({"face.w.exp_avg": np.zeros((2, 2), np.float32)})
    config = json.dumps({"model": {"window": 32}, "train": {"steps": 10}}).encode()
    state = json.dumps({"step": 10, "optimizer_steps": 10, "rng": {"cpu": "AAAA"}}).encode()
    put("checkpoint", "full", SEP.join([model, config, state, opt]))
    put("checkpoint", "no-optimizer", SEP.join([model, config, state]))


def av_cache_seeds():
    """fuzz_av_cache.cc: a flag byte, index.json, SEP, the shard (one clip)."""
    t, face, mels = 2, 4, 8
    rng = np.random.default_rng(3)
    clip = {"c/frames": rng.integers(0, 256, (t, face, face, 3)).astype(np.uint8),
            "c/mel": rng.standard_normal((4 * t, mels)).astype(np.float32),
            "c/f0": np.full(4 * t, 120.0, np.float32),
            "c/saliency": np.abs(rng.standard_normal(4 * t)).astype(np.float32)}
    for compress in (False, True):
        shard = npz(clip, compress)
        index = {"format": "ethead-av-cache", "version": 1, "fps": 25, "sample_rate": 16000,
                 "face_size": face, "mel_mean": -4.0, "mel_std": 2.0,
                 "front_end": {"mel": {"n_mels": mels}}, "baseline": "clip",
                 "shards": [{"file": "shards/shard_00000.npz", "bytes": len(shard), "clips": 1}],
                 "clips": [{"name": "c", "speaker": "s1", "source": "c.mp4", "emotion": 3,
                            "frames": t, "mel_frames": 4 * t,
                            "shard": "shards/shard_00000.npz"}]}
        body = json.dumps(index).encode() + SEP + shard
        tag = "deflated" if compress else "stored"
        put("av_cache", f"{tag}-sizes-as-recorded", b"B" + body)
        put("av_cache", f"{tag}-sizes-fixed-up", b"A" + body)


def tracker_seeds():
    """fuzz_tracker.cc: a byte (format mod 3, bit 2: a 30 fps video rate), the .npz."""
    n = 8
    rng = np.random.default_rng(5)
    f = np.float32
    smirk = {"pose_params": (rng.standard_normal((n, 3)) * 0.05).astype(f),
             "cam": np.tile(np.array([8.0, 0.0, 0.0], f), (n, 1)),
             "shape_params": np.zeros((n, 300), f),
             "expression_params": (rng.standard_normal((n, 50)) * 0.3).astype(f),
             "jaw_params": np.abs(rng.standard_normal((n, 3)) * 0.05).astype(f),
             "eyelid_params": np.zeros((n, 2), f), "fps": np.float64(30.0)}
    emoca = {"pose": (rng.standard_normal((n, 6)) * 0.05).astype(f),
             "exp": (rng.standard_normal((n, 50)) * 0.3).astype(f),
             "shape": np.zeros((n, 100), f), "cam": np.tile(np.array([8.0, 0.0, 0.0], f), (n, 1)),
             "fps": np.float64(30.0)}
    flame = {"exp": np.zeros((n, 50), f), "jaw": np.zeros((n, 3), f),
             "neck": np.zeros((n, 3), f), "shape": np.zeros(100, f), "fps": np.float64(25.0)}
    put("tracker", "smirk.npz", b"\x00" + npz(smirk, True))
    put("tracker", "smirk-valid-video-30fps.npz",
        b"\x04" + npz(dict(smirk, valid=np.array([1, 1, 0, 1, 1, 1, 1, 1], np.uint8)), False))
    put("tracker", "emoca.npz", b"\x01" + npz(emoca, True))
    put("tracker", "flame.npz", b"\x02" + npz(flame, True))


for fn in [wav_seeds, npy_seeds, npz_seeds, sequence_seeds, flame_seeds, safetensors_seeds,
           config_seeds, checkpoint_seeds, av_cache_seeds, tracker_seeds]:
    fn()
print("fuzz_seeds.py: seeds written under", os.path.normpath(ROOT))
