"""Imports an `ethead export` .glb / .gltf into Blender as the sequence it is:
the scene's frame rate set to the file's fps before the import (Blender's
importer places keys at time x scene fps and never reads a file's fps), the
frame range set to the sequence's frames (0 .. frames - 1), and the importer's
shading set to "Smooth" (with the default, Blender 3.4's add-on calls
numpy.bool, which the numpy Debian 12 ships has removed, and no glTF imports).

  blender --python scripts/blender_import.py -- clip.glb            # opens it
  blender -b scene.blend --python scripts/blender_import.py -- clip.glb

From another script: import_ethead_gltf(path) returns the mesh object.
Written for Blender 3.4 (Debian 12) and later; docs/gltf.md tells the same
steps by hand.
"""
import json
import struct
import sys

import bpy


def file_extras(path):
    """The top-level "extras" of a .glb or .gltf (fps, frames)."""
    data = open(path, "rb").read()
    if data[:4] == b"glTF":
        n, kind = struct.unpack_from("<I4s", data, 12)
        assert kind == b"JSON", f"{path}: the first GLB chunk is not JSON"
        doc = json.loads(data[20:20 + n])
    else:
        doc = json.loads(data)
    return doc.get("extras", {})


def import_ethead_gltf(path):
    extras = file_extras(path)
    scene = bpy.context.scene
    fps = float(extras.get("fps", 25))
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps  # exact for non-integer rates
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=path, import_shading="SMOOTH")
    frames = int(extras.get("frames", 0))
    if frames > 0:
        scene.frame_start, scene.frame_end = 0, frames - 1
    meshes = [o for o in bpy.data.objects if o not in before and o.type == "MESH"]
    assert meshes, f"{path}: no mesh imported"
    return meshes[0]


if __name__ == "__main__" and "--" in sys.argv:
    import_ethead_gltf(sys.argv[sys.argv.index("--") + 1])
