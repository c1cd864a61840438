"""Reads what `ethead export` wrote with nothing but numpy and prints JSON:
frame count, vertex and face counts, and the vertices of frame 0 (and of the
last frame for a point cache).

usage: read_meshes.py <out.npy | out.pc2 | folder of .obj | folder of .ply>

PC2 as its format defines it (the point cache of 3ds Max, Blender's Mesh Cache
modifier, Maya): char[12] "POINTCACHE2\0", int32 version (1), int32 points,
float32 start frame, float32 sample rate, int32 samples, then float32 x, y, z
per point per sample, little endian.
"""
import struct
import json
import os
import sys

import numpy as np


def read_obj(path):
    verts, faces = [], []
    with open(path) as f:
        for line in f:
            parts = line.split()
            if not parts:
                continue
            if parts[0] == "v":
                verts.append([float(x) for x in parts[1:4]])
            elif parts[0] == "f":
                faces.append([int(x.split("/")[0]) - 1 for x in parts[1:4]])
    return np.array(verts), np.array(faces)


def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    assert header[0] == "ply" and header[1] == "format binary_little_endian 1.0", header[:2]
    nv = int([h for h in header if h.startswith("element vertex")][0].split()[2])
    nf = int([h for h in header if h.startswith("element face")][0].split()[2])
    verts = np.frombuffer(data, dtype="<f4", count=nv * 3, offset=end).reshape(nv, 3)
    rec = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    faces = np.frombuffer(data, dtype=rec, count=nf, offset=end + nv * 12)
    assert (faces["n"] == 3).all()
    return verts.astype(np.float64), faces["i"].astype(np.int64)


def read_pc2(path):
    with open(path, "rb") as f:
        data = f.read()
    sig, version, points, start, rate, samples = struct.unpack_from("<12siiffi", data, 0)
    assert sig == b"POINTCACHE2\0", sig
    assert len(data) == 32 + samples * points * 12, (len(data), samples, points)
    v = np.frombuffer(data, dtype="<f4", offset=32).reshape(samples, points, 3)
    return {"frames": samples, "vertices": points, "version": version, "start_frame": start,
            "sample_rate": rate, "frame0": v[0].tolist(), "frame_last": v[-1].tolist()}


def main():
    path = sys.argv[1]
    if path.endswith(".pc2"):
        out = read_pc2(path)
    elif path.endswith(".npy"):
        arr = np.load(path)
        out = {"frames": arr.shape[0], "vertices": arr.shape[1], "dims": arr.shape[2],
               "dtype": str(arr.dtype), "frame0": arr[0].tolist()}
    else:
        files = sorted(f for f in os.listdir(path) if not f.startswith("."))  # .ethead-output
        reader = read_obj if files[0].endswith(".obj") else read_ply
        v, f = reader(os.path.join(path, files[0]))
        counts = [reader(os.path.join(path, name))[0].shape[0] for name in files]
        out = {"frames": len(files), "vertices": v.shape[0], "faces": f.shape[0],
               "all_vertex_counts_equal": len(set(counts)) == 1,
               "max_face_index": int(f.max()), "min_face_index": int(f.min()),
               "frame0": v.tolist(), "first_name": files[0]}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
