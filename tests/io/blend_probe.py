"""Run inside Blender's Python: open a .blend (or import a BVH) and print what the tests
check, as JSON.

    python blend_probe.py SCENE.blend POINTS.json   # POINTS: {"points": [[x, y, z], …],
                                                    #          "frames": [1, 5, …]}
"""

import json
import sys

import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

scene_path, points_path = sys.argv[1], sys.argv[2]
if scene_path.endswith(".bvh"):  # as a user imports it, the scene's rate taken from the file
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=scene_path, update_scene_fps=True,
                            update_scene_duration=True)
elif scene_path.endswith(".glb"):  # File › Import › glTF 2.0
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=scene_path)
else:
    bpy.ops.wm.open_mainfile(filepath=scene_path)
scene = bpy.context.scene
asked = json.load(open(points_path))
found = {"fps": scene.render.fps / scene.render.fps_base,
         "frame_start": scene.frame_start, "frame_end": scene.frame_end,
         "types": sorted(o.type for o in scene.objects), "cameras": {}, "vertices": {},
         "actions": [list(a.frame_range) for a in bpy.data.actions],
         "materials": [m.name for m in bpy.data.materials],
         "smooth": None}
width, height = scene.render.resolution_x, scene.render.resolution_y
for obj in scene.objects:
    if obj.type == "CAMERA":
        pixels = []
        for point in asked["points"]:
            x, y, _ = world_to_camera_view(scene, obj, Vector(point))
            pixels.append([x * width, (1.0 - y) * height])
        found["cameras"][obj.name] = {
            "pixels": pixels, "backgrounds": len(obj.data.background_images),
            "source": [b.image.source for b in obj.data.background_images if b.image]}
    if obj.type == "ARMATURE":
        found["bones"] = len(obj.data.bones)
meshes = sorted((o for o in scene.objects if o.type == "MESH"),
                key=lambda o: -len(o.data.vertices))  # the body (the importer adds bone shapes)
if meshes:
    found["smooth"] = all(p.use_smooth for p in meshes[0].data.polygons)
for frame in asked["frames"] if meshes else []:
    scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = meshes[0].evaluated_get(depsgraph)
    world = mesh.matrix_world
    found["vertices"][str(frame)] = [list(world @ v.co) for v in mesh.data.vertices]
print("PROBE" + json.dumps(found))
