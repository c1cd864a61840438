"""Renders one frame of an `ethead export` .glb / .gltf with Blender's Cycles
on the CPU (headless, no GPU or display needed), from the front:

  blender -b --factory-startup --python scripts/blender_render.py -- seq.glb 20 frame.png

The file is imported as scripts/blender_import.py does (the scene at the
file's fps, its frame range); the camera frames the head at that frame.
"""
import math
import os
import sys

import bpy
import numpy as np
from mathutils import Vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import blender_import  # noqa: E402

path, frame, out = sys.argv[sys.argv.index("--") + 1:][:3]
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
obj = blender_import.import_ethead_gltf(path)
scene.frame_set(int(frame))
ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
mesh = ev.to_mesh()
co = np.empty(len(mesh.vertices) * 3)
mesh.vertices.foreach_get("co", co)
mw = np.array(ev.matrix_world)
co = co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3]
ev.to_mesh_clear()
lo, hi = co.min(0), co.max(0)
centre, size = Vector((lo + hi) / 2), float((hi - lo).max())

material = bpy.data.materials.new("skin")
material.use_nodes = True
bsdf = material.node_tree.nodes["Principled BSDF"]
bsdf.inputs["Base Color"].default_value = (0.80, 0.62, 0.52, 1.0)
bsdf.inputs["Roughness"].default_value = 0.55
obj.data.materials.clear()
obj.data.materials.append(material)

# The face looks along -y in Blender (glTF's +z after the importer's Y-up -> Z-up).
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
scene.collection.objects.link(cam)
cam.location = centre + Vector((0.0, -3.2 * size, 0.0))
cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
cam.data.lens = 85
scene.camera = cam
for loc, energy in (((1.0, -2.0, 1.2), 25.0), ((-1.5, -1.0, 0.3), 6.0)):
    light = bpy.data.objects.new("light", bpy.data.lights.new("light", "POINT"))
    light.data.energy = energy
    light.location = centre + Vector(loc) * size * 3
    scene.collection.objects.link(light)
world = bpy.data.worlds.new("world")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.9, 0.9, 0.92, 1.0)
world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.15
scene.world = world
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = 32
scene.cycles.use_denoising = False  # Debian builds Cycles without OpenImageDenoise
scene.render.resolution_x = scene.render.resolution_y = 480
scene.render.filepath = os.path.abspath(out)
bpy.ops.render.render(write_still=True)
print(f"blender_render: wrote {out} (frame {frame})")
