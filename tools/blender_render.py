"""Inside Blender's Python: render one frame of a pfmocap .blend through one of its
cameras at half its size, the film transparent (the subject alone), lit by a sun, with
Cycles on the CPU.

    python blender_render.py SCENE.blend CAMERA FRAME OUT.png [SAMPLES]
"""

import math
import sys

import bpy

scene_path, camera, frame, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
samples = int(sys.argv[5]) if len(sys.argv) > 5 else 32
bpy.ops.wm.open_mainfile(filepath=scene_path)
scene = bpy.context.scene
scene.camera = bpy.data.objects[camera]
scene.render.resolution_x = scene.camera["width"]
scene.render.resolution_y = scene.camera["height"]
scene.render.resolution_percentage = 50
scene.frame_set(frame)
scene.render.engine = "CYCLES"
scene.cycles.device = "CPU"
scene.cycles.samples = samples
scene.render.film_transparent = True
scene.render.image_settings.file_format = "PNG"
scene.render.image_settings.color_mode = "RGBA"
sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
sun.data.energy = 3.0
sun.rotation_euler = (math.radians(40), 0.0, math.radians(30))
scene.collection.objects.link(sun)
world = bpy.data.worlds.new("world")
world.use_nodes = True
world.node_tree.nodes["Background"].inputs[1].default_value = 0.6
scene.world = world
scene.render.filepath = out
bpy.ops.render.render(write_still=True)
