"""Silhouette agreement of two surfaces in the cameras of a rig (shared by the body tests)."""

import numpy as np

from pfmocap.geometry.rigs import ring_rig
from pfmocap.vision.raster import intersection_over_union, rasterise

RIG = ring_rig(4)  # 640 × 480, 3.8 m away: the subject is about 300 px tall


def poses(layout) -> np.ndarray:
    """The rest pose and a bent one (elbow, shoulder, hip, knee, spine twist)."""
    states = np.zeros((2, layout.size))
    for name, angle in (("l_elbow.flex", 70), ("l_shoulder.y", 50), ("r_hip.x", -35),
                        ("r_knee.flex", 45), ("spine.z", 17)):
        states[1, layout.index(name)] = np.radians(angle)
    return states


def silhouette_agreement(vertices_a, faces_a, vertices_b, faces_b, rig=RIG) -> list[float]:
    """IoU of the two surfaces' silhouettes in every camera."""
    return [intersection_over_union(rasterise(c.project(vertices_a), faces_a, c.size),
                                    rasterise(c.project(vertices_b), faces_b, c.size))
            for c in rig]
