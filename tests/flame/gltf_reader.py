"""An independent glTF 2.0 reader written from the specification (numpy only):
evaluates the animated, skinned, morphed mesh of a .gltf / .glb at frame k and
compares it with the .obj meshes `ethead export --format obj` wrote.

  usage: gltf_reader.py <file.gltf|file.glb> <obj folder> k [k ...]

Prints JSON: per frame k the largest vertex distance (metres) to frame_<k>.obj,
and the same with the pose-corrective morph targets or the joint translation
channels left out (so a test sees that they matter).

What it follows (glTF 2.0 specification, sections 3.6 accessors, 3.7.2 morph
targets, 3.7.3 skins, 3.11 animations): accessors read through their
bufferView (byteOffset, byteStride, normalized integers); node local matrix =
matrix or T * R * S; world = parent world * local; morph: POSITION + sum_i w_i
target_i.POSITION; skin: sum_k weight_k * jointMatrix[joint_k] with
jointMatrix_j = inverse(world(mesh node)) * world(joint_j) * inverseBind_j,
then the mesh node's world matrix; animation samplers LINEAR (rotation: slerp),
STEP.
"""
import base64
import json
import os
import struct
import sys

import numpy as np

COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
             5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def load(path):
    data = open(path, "rb").read()
    if data[:4] == b"glTF":
        magic, version, length = struct.unpack_from("<4sII", data, 0)
        assert version == 2 and length == len(data), (version, length, len(data))
        at, doc, bin_chunk = 12, None, None
        while at < length:
            clen, ctype = struct.unpack_from("<I4s", data, at)
            chunk = data[at + 8:at + 8 + clen]
            if ctype == b"JSON":
                doc = json.loads(chunk.decode("utf-8"))
            elif ctype == b"BIN\0":
                bin_chunk = chunk
            at += 8 + clen
        buffers = [bin_chunk if "uri" not in b else None for b in doc["buffers"]]
    else:
        doc = json.loads(data.decode("utf-8"))
        buffers = []
        for b in doc["buffers"]:
            uri = b["uri"]
            if uri.startswith("data:"):
                buffers.append(base64.b64decode(uri.split(",", 1)[1]))
            else:
                buffers.append(open(os.path.join(os.path.dirname(path), uri), "rb").read())
    return doc, buffers


def accessor(doc, buffers, index):
    a = doc["accessors"][index]
    assert "sparse" not in a, "sparse accessors are not used by ethead"
    dtype = np.dtype(COMPONENT[a["componentType"]]).newbyteorder("<")
    n, count = WIDTH[a["type"]], a["count"]
    view = doc["bufferViews"][a["bufferView"]]
    buf = buffers[view["buffer"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    elem = dtype.itemsize * n
    stride = view.get("byteStride", elem)
    assert start + stride * (count - 1) + elem <= view.get("byteOffset", 0) + view["byteLength"]
    raw = np.frombuffer(buf, dtype=np.uint8, count=stride * (count - 1) + elem, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, elem), strides=(stride, 1))
    out = np.ascontiguousarray(rows).view(dtype).reshape(count, n).astype(np.float64)
    if a.get("normalized", False):
        info = np.iinfo(dtype)
        out = np.maximum(out / info.max, -1.0)
    if a["type"] == "MAT4":
        out = out.reshape(count, 4, 4).transpose(0, 2, 1)  # column-major on disk
    return out


def quat_to_matrix(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def slerp(a, b, t):
    d = float(np.dot(a, b))
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:
        q = a + t * (b - a)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - t) * th) * a + np.sin(t * th) * b) / np.sin(th)


def sample(doc, buffers, sampler, path, time):
    times = accessor(doc, buffers, sampler["input"])[:, 0]
    values = accessor(doc, buffers, sampler["output"])
    interp = sampler.get("interpolation", "LINEAR")
    assert interp in ("LINEAR", "STEP"), interp
    per = values.shape[0] // len(times)  # several values a key for "weights"
    values = values.reshape(len(times), per * values.shape[1])
    if time <= times[0]:
        return values[0]
    if time >= times[-1]:
        return values[-1]
    i = int(np.searchsorted(times, time, side="right")) - 1
    if interp == "STEP":
        return values[i]
    t = (time - times[i]) / (times[i + 1] - times[i])
    if path == "rotation":
        return slerp(values[i], values[i + 1], t)
    return (1 - t) * values[i] + t * values[i + 1]


def trs(node, anim):
    if "matrix" in node and not anim:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    t = np.array(anim.get("translation", node.get("translation", [0, 0, 0])), dtype=np.float64)
    r = np.array(anim.get("rotation", node.get("rotation", [0, 0, 0, 1])), dtype=np.float64)
    s = np.array(anim.get("scale", node.get("scale", [1, 1, 1])), dtype=np.float64)
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(r) * s[None, :]
    m[:3, 3] = t
    return m


def evaluate(doc, buffers, time, skip_pose_targets=False, skip_translations=False):
    nodes = doc["nodes"]
    animated = [dict() for _ in nodes]
    for ch in doc["animations"][0]["channels"]:
        path = ch["target"]["path"]
        if skip_translations and path == "translation":
            continue
        sampler = doc["animations"][0]["samplers"][ch["sampler"]]
        animated[ch["target"]["node"]][path] = sample(doc, buffers, sampler, path, time)
    world = [None] * len(nodes)

    def visit(i, parent):
        world[i] = parent @ trs(nodes[i], {k: v for k, v in animated[i].items() if k != "weights"})
        for c in nodes[i].get("children", []):
            visit(c, world[i])

    for root in doc["scenes"][doc.get("scene", 0)]["nodes"]:
        visit(root, np.eye(4))
    mesh_node = next(i for i, n in enumerate(nodes) if "mesh" in n and "skin" in n)
    mesh = doc["meshes"][nodes[mesh_node]["mesh"]]
    prim = mesh["primitives"][0]
    pos = accessor(doc, buffers, prim["attributes"]["POSITION"])
    weights = animated[mesh_node].get("weights",
                                      nodes[mesh_node].get("weights", mesh.get("weights", [])))
    names = mesh.get("extras", {}).get("targetNames", [])
    for i, target in enumerate(prim.get("targets", [])):
        if skip_pose_targets and i < len(names) and names[i].startswith("pose_"):
            continue
        pos = pos + weights[i] * accessor(doc, buffers, target["POSITION"])
    skin = doc["skins"][nodes[mesh_node]["skin"]]
    ibm = accessor(doc, buffers, skin["inverseBindMatrices"])
    inv_mesh = np.linalg.inv(world[mesh_node])
    jm = np.stack([inv_mesh @ world[j] @ ibm[k] for k, j in enumerate(skin["joints"])])
    joints = accessor(doc, buffers, prim["attributes"]["JOINTS_0"]).astype(np.int64)
    w = accessor(doc, buffers, prim["attributes"]["WEIGHTS_0"])
    h = np.concatenate([pos, np.ones((len(pos), 1))], 1)
    blended = np.einsum("vk,vkij->vij", w, jm[joints])  # (V, 4, 4)
    skinned = np.einsum("vij,vj->vi", blended, h)
    return (skinned @ world[mesh_node].T)[:, :3]


def read_obj(path):
    return np.array([[float(x) for x in line.split()[1:4]] for line in open(path)
                     if line.startswith("v ")])


def main():
    path, objs, frames = sys.argv[1], sys.argv[2], [int(k) for k in sys.argv[3:]]
    doc, buffers = load(path)
    fps = doc.get("extras", {}).get("fps", 25.0)
    times = accessor(doc, buffers, doc["animations"][0]["samplers"][0]["input"])[:, 0]
    out = {"frames": len(times), "morph_targets": len(doc["meshes"][0]["primitives"][0]["targets"]),
           "per_frame": {}}
    for k in frames:
        ref = read_obj(os.path.join(objs, "frame_%06d.obj" % k))
        time = k / fps
        err = lambda v: float(np.linalg.norm(v - ref, axis=1).max())
        out["per_frame"][str(k)] = {
            "max_error_m": err(evaluate(doc, buffers, time)),
            "without_pose_targets_m": err(evaluate(doc, buffers, time, skip_pose_targets=True)),
            "without_translations_m": err(evaluate(doc, buffers, time, skip_translations=True)),
            # halfway to the next key: interpolated, so it need not match frame k
            "midway_m": err(evaluate(doc, buffers, time + 0.5 / fps)) if k + 1 < len(times) else 0,
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
