"""Build a Blender scene from a spec, inside Blender's Python (bpy); no pfmocap import.

    python blend_scene.py SPEC.json                 # a Python with bpy (pip install bpy)
    blender -b --python blend_scene.py -- SPEC.json

SPEC: {"glb": path, "out": path, "fps": float, "frames": int, "cameras": [{"name", "K"
(3×3), "R" (3×3), "t" (3), "size" [w, h], "background": {"kind": "sequence"|"movie",
"path", "offset"} or null}]}. The GLB (pfmocap's skinned, animated subject) is imported
(glTF's Y up becomes Blender's Z up, pfmocap's own world); the scene plays at the capture
rate, its frame k the motion's frame k; each camera is an OpenCV camera turned into Blender's
(x right, y up, looking down −z), its focal length and principal point as lens and shift
(lens distortion is not modelled), the session's pictures as its background.
"""

from __future__ import annotations

import json
import sys
from fractions import Fraction

import bpy


def build(spec: dict) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rate = Fraction(spec["fps"]).limit_denominator(1001)
    scene.render.fps, scene.render.fps_base = rate.numerator, rate.denominator
    scene.frame_start, scene.frame_end = 0, int(spec["frames"]) - 1  # the importer's frame
    # k is the motion's frame k (its time k / fps)
    bpy.ops.import_scene.gltf(filepath=spec["glb"])
    for action in bpy.data.actions:  # the glTF importer names its frames from the GLB's times
        action.use_fake_user = True
    cameras = spec["cameras"]
    if cameras:
        width, height = cameras[0]["size"]
        scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
    for camera in cameras:
        add_camera(scene, camera)
    bpy.ops.wm.save_as_mainfile(filepath=spec["out"])


def add_camera(scene, camera: dict) -> None:
    K, R, t = camera["K"], camera["R"], camera["t"]
    width, height = camera["size"]
    data = bpy.data.cameras.new(camera["name"])
    largest = max(width, height)
    data.sensor_fit = "HORIZONTAL" if width >= height else "VERTICAL"
    data.sensor_width = data.sensor_height = 36.0
    data.lens = K[0][0] * 36.0 / largest
    data.shift_x = (width / 2.0 - K[0][2]) / largest
    data.shift_y = (K[1][2] - height / 2.0) / largest
    obj = bpy.data.objects.new(camera["name"], data)
    obj["width"], obj["height"] = int(width), int(height)  # its pictures' size, in pixels
    scene.collection.objects.link(obj)
    centre = [-sum(R[k][i] * t[k] for k in range(3)) for i in range(3)]  # −Rᵀ t
    flip = (1.0, -1.0, -1.0)  # OpenCV's y down, z forward → Blender's y up, −z forward
    rows = [[R[j][i] * flip[j] for j in range(3)] + [centre[i]] for i in range(3)]
    from mathutils import Matrix

    obj.matrix_world = Matrix(rows + [[0.0, 0.0, 0.0, 1.0]])
    background = camera.get("background")
    if background:
        image = bpy.data.images.load(background["path"])
        image.source = "SEQUENCE" if background["kind"] == "sequence" else "MOVIE"
        data.show_background_images = True
        picture = data.background_images.new()
        picture.image = image
        picture.image_user.frame_start = 0
        picture.image_user.frame_offset = int(background.get("offset", 0))
        picture.image_user.frame_duration = scene.frame_end + 1
        picture.image_user.use_auto_refresh = True


if __name__ == "__main__":
    arguments = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    with open(arguments[0]) as stream:
        build(json.load(stream))
