"""Where the subject is, from the masks alone: the rays through the masks' centroids.

The point nearest (least squares) every camera's ray through its mask's centroid
lies near the body's centre of area. The initialiser starts the root there; the
tracker moves its particles' root by how far that point moved since the last
frame (``TrackerSettings.follow_centroid``), since the random walk alone cannot
keep up with a body running at 2 m/s (4 cm a frame at 60 Hz against a σ of 8 mm).
"""

from __future__ import annotations

import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.triangulation import nearest_point


def triangulate_mask_centres(session, observation) -> np.ndarray:
    """The point (3,) nearest (least squares) the rays through every mask's centroid."""
    origins, directions = [], []
    for camera, mask in zip(session.cameras, observation.masks, strict=True):
        if mask is None or not mask.any():
            continue
        ys, xs = np.nonzero(mask)
        origin, direction = camera.ray(np.array([xs.mean(), ys.mean()]))
        origins.append(origin)
        directions.append(direction)
    if len(origins) < 2:
        raise InputError(f"{session.path}: frame {observation.t} has masks in fewer than two "
                         "cameras; the subject cannot be located")
    return nearest_point(np.array(origins), np.array(directions))
