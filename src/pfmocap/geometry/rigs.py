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


#: the rigs of ``pfmocap synth``: cameras, image size, azimuths (deg), height, aim height.
RIG_LAYOUTS = {
    # four colour cameras in the corners of the capture area, about 2 m high (HumanEva-II)
    "humaneva4": dict(size=(656, 490), azimuths=(45.0, 135.0, 225.0, 315.0), height=2.0,
                      aim=1.0, radius=4.0),
    # eight cameras in a circle at chest height
    "ring8": dict(size=(640, 480), azimuths=tuple(22.5 + 45.0 * k for k in range(8)),
                  height=1.5, aim=0.9, radius=4.5),
    # four high cameras looking down, like the bodytrack office
    "ceiling4": dict(size=(640, 480), azimuths=(30.0, 120.0, 210.0, 300.0), height=2.9,
                     aim=0.6, radius=3.2),
}


def named_rig(name: str, centre: Sequence[float] = (0.0, 0.0), radius: float | None = None,
              focal: float | None = None) -> CameraRig:
    """One of :data:`RIG_LAYOUTS` round ``centre`` (x, y); ``radius`` is the cameras'
    horizontal distance from it (default: the layout's), ``focal`` in pixels (default: a
    64° horizontal field of view)."""
    from pfmocap.errors import InputError

    if name not in RIG_LAYOUTS:
        raise InputError(f"unknown rig {name!r}; choose one of {', '.join(RIG_LAYOUTS)}")
    layout = RIG_LAYOUTS[name]
    width, height = layout["size"]
    radius = layout["radius"] if radius is None else radius
    focal = 0.8 * width if focal is None else focal
    cx, cy = centre
    cameras = []
    for k, azimuth in enumerate(np.radians(layout["azimuths"])):
        position = (cx + radius * np.cos(azimuth), cy + radius * np.sin(azimuth),
                    layout["height"])
        cameras.append(Camera.look_at(f"cam{k + 1}", position, (cx, cy, layout["aim"]),
                                      (width, height), focal))
    return CameraRig(cameras)
