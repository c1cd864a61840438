"""Run inside Blender (blender -b --factory-startup --python blender_eval.py
-- <mode> ...): every frame of an `ethead export` as Blender evaluates it, in
world coordinates (Blender's Z-up), written as one .npy (T, V, 3), and the
scene's fps and frame range as JSON on the last line of standard output.

  gltf <file.glb|file.gltf> <out.npy>        scripts/blender_import.py's import
  pc2 <frame_000000.obj> <seq.pc2> <out.npy> the OBJ importer's defaults, and a
                                             Mesh Cache modifier (PC2) at its defaults
"""
import json
import os
import sys

import bpy
import numpy as np

args = sys.argv[sys.argv.index("--") + 1:]
mode = args[0]
src = os.environ["ETHEAD_SOURCE_DIR"]
sys.path.insert(0, os.path.join(src, "scripts"))
import blender_import  # noqa: E402

bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
if mode == "gltf":
    obj = blender_import.import_ethead_gltf(args[1])
    out = args[2]
    frames = range(scene.frame_start, scene.frame_end + 1)
else:
    bpy.ops.wm.obj_import(filepath=args[1])
    obj = bpy.context.selected_objects[0]
    cache = obj.modifiers.new("ethead", "MESH_CACHE")
    cache.cache_format = "PC2"
    cache.filepath = args[2]
    out = args[3]
    with open(args[2], "rb") as f:
        n_frames = int.from_bytes(f.read(32)[28:32], "little")  # PC2 header: numSamples
    frames = range(0, n_frames)
result = []
for f in frames:
    scene.frame_set(f)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    mw = np.array(ev.matrix_world)
    result.append(co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3])
    ev.to_mesh_clear()
np.save(out, np.stack(result))
keys = obj.data.shape_keys.key_blocks if obj.data.shape_keys else []
print(json.dumps({"fps": scene.render.fps / scene.render.fps_base, "frame_start": scene.frame_start,
                  "frame_end": scene.frame_end, "shape_keys": max(0, len(keys) - 1),
                  "slider_ranges": sorted({(k.slider_min, k.slider_max) for k in list(keys)[1:]})}))
