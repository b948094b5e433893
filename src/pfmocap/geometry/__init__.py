"""Geometry: batched rotations, camera models and rigs, ray casting, triangulation.

Units are metres and radians; the world is z up (DESIGN.md's conventions).
"""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "camera": ("Camera", "CameraRig"),
    "rigs": ("named_rig", "ring_rig"),
    "raycast": ("first_hits",),
    "rotations": ("Z_UP_TO_Y_UP", "axis_angle_to_matrix", "euler_to_matrix",
                  "expmap_to_matrix", "matrix_to_euler", "matrix_to_expmap",
                  "matrix_to_quaternion", "quaternion_to_matrix"),
    "triangulation": ("triangulate", "triangulate_many"),
})
