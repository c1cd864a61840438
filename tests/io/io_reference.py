"""Independent reference for the io tests: numpy's own .npy/.npz code, and a
safetensors writer/reader in a few lines of struct + json (as the format spec
describes it), used to check ethead's readers and writers both ways.

usage: io_reference.py write-npy DIR      numpy writes arrays + raw bytes
       io_reference.py check-npy DIR      numpy reads what ethead wrote
       io_reference.py write-st FILE RAWDIR   independent safetensors writer
       io_reference.py check-st FILE      independent safetensors reader
       io_reference.py write-bad DIR      malformed inputs
       io_reference.py write-strict DIR   inputs numpy refuses, unsigned dtypes
       io_reference.py write-st-unsigned DIR  U16/U32/U64 safetensors + their values as int64
"""
import io
import json
import os
import struct
import sys
import zipfile

import numpy as np

DTYPES = ["float16", "float32", "float64", "int8", "int16", "int32", "int64", "uint8", "bool"]


def arrays():
    rng = np.random.default_rng(1234)
    out = {}
    for i, dt in enumerate(DTYPES):
        shape = [(3, 4), (2, 3, 5), (7,), (1, 1, 2, 3), (0, 3), (), (4, 2), (5, 1), (3, 3)][i]
        if dt == "bool":
            a = rng.random(shape) > 0.5
        elif dt.startswith("float"):
            a = (rng.standard_normal(shape) * 100).astype(dt)
        else:
            info = np.iinfo(dt)
            a = rng.integers(info.min, info.max, size=shape, dtype=dt, endpoint=True)
        out[dt] = np.asarray(a, dtype=dt)
    return out


def write_raw(d, name, a):
    with open(os.path.join(d, name + ".raw"), "wb") as f:
        f.write(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes())
    with open(os.path.join(d, name + ".json"), "w") as f:
        json.dump({"dtype": str(a.dtype), "shape": list(a.shape)}, f)


def write_npy(d):
    arrs = arrays()
    for k, a in arrs.items():
        np.save(os.path.join(d, k + ".npy"), a)
        write_raw(d, k, a)
    np.savez(os.path.join(d, "stored.npz"), **arrs)
    np.savez_compressed(os.path.join(d, "deflated.npz"), **arrs)
    f = np.asfortranarray(np.arange(24, dtype=np.float64).reshape(2, 3, 4))
    np.save(os.path.join(d, "fortran.npy"), f)
    write_raw(d, "fortran", f)
    b = np.arange(12, dtype=">i4").reshape(3, 4) * 1000003
    np.save(os.path.join(d, "bigendian.npy"), b)
    write_raw(d, "bigendian", b.astype("<i4"))
    np.savez(os.path.join(d, "unsupported.npz"), ok=np.zeros(3, np.float32),
             weird=np.zeros(3, np.complex64))


def check_npy(d):
    arrs = arrays()
    for k, a in arrs.items():
        got = np.load(os.path.join(d, "ours_" + k + ".npy"))
        assert got.dtype == a.dtype and got.shape == a.shape, (k, got.dtype, got.shape)
        assert np.array_equal(got, a), k
    for name in ["ours_stored.npz", "ours_deflated.npz"]:
        with np.load(os.path.join(d, name)) as z:
            assert sorted(z.files) == sorted(arrs), (name, z.files)
            for k, a in arrs.items():
                assert z[k].dtype == a.dtype and z[k].shape == a.shape, (name, k)
                assert np.array_equal(z[k], a), (name, k)
    import zipfile
    with zipfile.ZipFile(os.path.join(d, "ours_stored.npz")) as z:
        assert all(i.compress_type == zipfile.ZIP_STORED for i in z.infolist())
    with zipfile.ZipFile(os.path.join(d, "ours_deflated.npz")) as z:
        assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist())
    print("ok")


ST = {"float64": "F64", "float32": "F32", "float16": "F16", "int64": "I64", "int32": "I32",
      "int16": "I16", "int8": "I8", "uint8": "U8", "bool": "BOOL"}


def st_blob(tensors, metadata=None, pad=True):
    header, data = {}, b""
    if metadata:
        header["__metadata__"] = metadata
    for name, (dtype, shape, raw) in tensors.items():
        header[name] = {"dtype": dtype, "shape": shape,
                        "data_offsets": [len(data), len(data) + len(raw)]}
        data += raw
    h = json.dumps(header).encode()
    if pad:
        h += b" " * ((8 - len(h) % 8) % 8)
    return struct.pack("<Q", len(h)) + h + data


def write_st(path, rawdir):
    arrs = arrays()
    tensors = {}
    for k, a in arrs.items():
        tensors["t." + k] = (ST[k], list(a.shape), a.astype(a.dtype.newbyteorder("<")).tobytes())
        write_raw(rawdir, "st_" + k, a)
    # bf16: the upper halves of float32 values
    f = (np.random.default_rng(7).standard_normal((4, 6)) * 3).astype(np.float32)
    bf = (f.view(np.uint32) >> 16).astype(np.uint16)
    tensors["t.bfloat16"] = ("BF16", [4, 6], bf.astype("<u2").tobytes())
    with open(os.path.join(rawdir, "st_bfloat16.raw"), "wb") as o:
        o.write(bf.astype("<u2").tobytes())
    # an odd-sized tensor first, so that later ones are misaligned: exercises the copy path
    tensors = {"a.odd": ("U8", [3], b"\x01\x02\x03"), **tensors}
    with open(path, "wb") as o:
        o.write(st_blob(tensors, {"format": "pt", "source": "io_reference.py"}, pad=False))


def check_st(path):
    with open(path, "rb") as f:
        blob = f.read()
    (n,) = struct.unpack("<Q", blob[:8])
    assert n % 8 == 0, "header not padded to 8 bytes"
    header = json.loads(blob[8:8 + n])
    data = blob[8 + n:]
    meta = header.pop("__metadata__")
    # The version ethead stamps on every file it writes (io/safetensors.h).
    assert meta == {"format": "pt", "who": "ethead", "ethead.format_version": "1"}, meta
    arrs = arrays()
    inv = {v: k for k, v in ST.items()}
    end = 0
    for name in sorted(header):
        e = header[name]
        b, en = e["data_offsets"]
        assert b == end, "data not contiguous in sorted order"
        end = en
        a = np.frombuffer(data[b:en], dtype=np.dtype(inv[e["dtype"]]).newbyteorder("<"))
        ref = arrs[name[2:]]
        assert list(ref.shape) == e["shape"], name
        assert np.array_equal(a.reshape(ref.shape), ref), name
    assert end == len(data)
    print("ok")


def write_bad(d):
    one = {"x": ("F32", [2], struct.pack("<2f", 1.0, 2.0))}
    good = st_blob(one)
    open(os.path.join(d, "short.safetensors"), "wb").write(b"\x10\x00\x00")
    open(os.path.join(d, "hdr_past_end.safetensors"), "wb").write(
        struct.pack("<Q", 10 ** 6) + good[8:])
    open(os.path.join(d, "truncated_header.safetensors"), "wb").write(good[:20])
    h = json.dumps({"x": {"dtype": "F32", "shape": [4], "data_offsets": [0, 16]}}).encode()
    open(os.path.join(d, "offsets_out.safetensors"), "wb").write(
        struct.pack("<Q", len(h)) + h + struct.pack("<2f", 1.0, 2.0))
    h = json.dumps({"a": {"dtype": "F32", "shape": [2], "data_offsets": [0, 8]},
                    "b": {"dtype": "F32", "shape": [2], "data_offsets": [4, 12]}}).encode()
    open(os.path.join(d, "overlap.safetensors"), "wb").write(
        struct.pack("<Q", len(h)) + h + bytes(12))
    h = json.dumps({"a": {"dtype": "C64", "shape": [1], "data_offsets": [0, 8]}}).encode()
    open(os.path.join(d, "bad_dtype.safetensors"), "wb").write(
        struct.pack("<Q", len(h)) + h + bytes(8))
    h = b"{not json"
    open(os.path.join(d, "bad_json.safetensors"), "wb").write(struct.pack("<Q", len(h)) + h)
    open(os.path.join(d, "not_zip.npz"), "wb").write(b"PK\x03\x04 this is not a zip")


def npy_with_header(d, name, descr, shape, data):
    """An .npy whose header numpy's own writer formats, for any shape."""
    f = io.BytesIO()
    np.lib.format.write_array_header_1_0(f, {"descr": descr, "fortran_order": False,
                                             "shape": shape})
    path = os.path.join(d, name)
    with open(path, "wb") as out:
        out.write(f.getvalue() + data)
    return path


def expect_refused(fn, exc, text=""):
    try:
        fn()
    except exc as e:
        assert text in str(e), str(e)
        return
    raise AssertionError("numpy accepted it")


def write_strict(d):
    # Shapes no numpy array can have: a negative dimension (np.load of numpy
    # 1.24 happens to read (-58, 50) as (58, 50), because reshape takes a
    # negative entry as "infer", but the array constructor refuses it), and
    # one whose byte count overflows int64.
    npy_with_header(d, "negshape.npy", "<f4", (-58, 50), bytes(58 * 50 * 4))
    expect_refused(lambda: np.empty((-58, 50), np.float32), ValueError, "negative dimensions")
    p = npy_with_header(d, "hugeshape.npy", "<f4", (2 ** 62, 8), bytes(64))
    expect_refused(lambda: np.empty((2 ** 62, 8), np.float32), ValueError, "array is too big")
    expect_refused(lambda: np.load(p), ValueError)
    # A stored member with one data byte flipped, and a deflated member whose
    # recorded CRC (local header and central directory) is wrong.
    a = np.arange(100, dtype=np.float32)
    for name, compress in (("badcrc_stored.npz", False), ("badcrc_deflated.npz", True)):
        path = os.path.join(d, name)
        (np.savez_compressed if compress else np.savez)(path, ok=np.ones(3), a=a)
        blob = bytearray(open(path, "rb").read())
        with zipfile.ZipFile(path) as z:
            info = z.getinfo("a.npy")
        if compress:
            bad = struct.pack("<I", info.CRC ^ 0x1)
            blob[info.header_offset + 14:info.header_offset + 18] = bad
            cd = blob.find(b"PK\x01\x02")  # central directory entries
            while blob[cd + 46:cd + 46 + struct.unpack("<H", blob[cd + 28:cd + 30])[0]] != b"a.npy":
                cd = blob.find(b"PK\x01\x02", cd + 4)
                assert cd >= 0
            blob[cd + 16:cd + 20] = bad
        else:
            pos = blob.find(a.tobytes())
            assert pos >= 0
            blob[pos + 40] ^= 0xFF
        open(path, "wb").write(bytes(blob))
        expect_refused(lambda: np.load(path)["a"], zipfile.BadZipFile, "Bad CRC-32")
    # Unsigned integers wider than a byte, with their extremes; numpy's astype
    # gives the widened values (uint16 -> int32, uint32 -> int64, uint64 -> int64).
    u = {
        "u16": np.array([0, 1, 32767, 32768, 65535], dtype=np.uint16),
        "u32": np.array([[0, 1, 2], [2 ** 31 - 1, 2 ** 31, 2 ** 32 - 1]], dtype=np.uint32),
        "u64": np.array([0, 1, 2 ** 32, 2 ** 63 - 1], dtype=np.uint64),
        "faces": np.arange(5023 * 3, dtype=np.uint32).reshape(5023, 3)[::-1].copy(),
        "u32be": np.array([1, 2 ** 32 - 2, 70000], dtype=">u4"),
    }
    wide = {"u16": np.int32, "u32": np.int64, "u64": np.int64, "faces": np.int64,
            "u32be": np.int64}
    np.savez(os.path.join(d, "unsigned.npz"), **u)
    for k, a in u.items():
        np.save(os.path.join(d, k + ".npy"), a)
        w = a.astype(wide[k])
        assert (w.astype(np.float64) == a.astype(np.float64)).all()
        write_raw(d, k + "_wide", w)
    np.save(os.path.join(d, "u64_big.npy"), np.array([5, 2 ** 63], dtype=np.uint64))


def write_st_unsigned(d):
    """U16, U32 and U64 tensors with their extreme values (u.safetensors), each
    one's values as little-endian int64 (<name>.i8), and a U64 past int64's
    range (u64_over.safetensors)."""
    rng = np.random.default_rng(11)
    arrays_ = {
        "u16": np.concatenate([[0, 1, 65535, 32768], rng.integers(0, 65536, 8)]).astype("<u2"),
        "u32": np.concatenate([[0, 1, 2**32 - 1, 2**31],
                               rng.integers(0, 2**32, 8)]).astype("<u4").reshape(3, 4),
        "u64": np.array([0, 1, 2**63 - 1, 2**40 + 3], dtype="<u8"),
    }
    names = {"u16": "U16", "u32": "U32", "u64": "U64"}
    tensors = {k: (names[k], list(a.shape), a.tobytes()) for k, a in arrays_.items()}
    with open(os.path.join(d, "u.safetensors"), "wb") as o:
        o.write(st_blob(tensors))
    for k, a in arrays_.items():
        with open(os.path.join(d, k + ".i8"), "wb") as o:
            o.write(a.astype("<i8").tobytes())
    over = np.array([5, 2**63 + 7], dtype="<u8")
    with open(os.path.join(d, "u64_over.safetensors"), "wb") as o:
        o.write(st_blob({"big": ("U64", [2], over.tobytes())}))


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "write-npy":
        write_npy(sys.argv[2])
    elif cmd == "check-npy":
        check_npy(sys.argv[2])
    elif cmd == "write-st":
        write_st(sys.argv[2], sys.argv[3])
    elif cmd == "check-st":
        check_st(sys.argv[2])
    elif cmd == "write-bad":
        write_bad(sys.argv[2])
    elif cmd == "write-strict":
        write_strict(sys.argv[2])
    elif cmd == "write-st-unsigned":
        write_st_unsigned(sys.argv[2])
    else:
        sys.exit("unknown command " + cmd)
