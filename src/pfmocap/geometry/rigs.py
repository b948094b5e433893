"""Camera rigs for synthetic sessions and tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pfmocap.geometry.camera import Camera, CameraRig


def ring_rig(n_cameras: int = 4, radius: float = 3.8, height: float = 1.2,
             target: Sequence[float] = (0.0, 0.0, 0.9), size: tuple[int, int] = (640, 480),
             focal: float = 650.0, first_azimuth_deg: float = -70.0) -> CameraRig:
    """``n_cameras`` cameras evenly round a circle of ``radius`` metres at ``height``, all
    looking at ``target``; the first one at ``first_azimuth_deg`` from +x (−70°: in front
    of a subject facing −y, a little to their left)."""
    azimuths = np.radians(first_azimuth_deg) + 2 * np.pi * np.arange(n_cameras) / n_cameras
    return CameraRig([Camera.look_at(f"cam{i + 1}", (radius * np.cos(a), radius * np.sin(a),
                                                     height), target, size, focal)
                      for i, a in enumerate(azimuths)])
