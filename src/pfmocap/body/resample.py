"""Resampling a skeleton's motion in time: translations and angles linearly, rotations in
exponential map by spherical interpolation (scipy's Slerp)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from pfmocap.body.skeleton import Skeleton
from pfmocap.errors import InputError


def resample_states(skeleton: Skeleton, states: np.ndarray, fps_in: float,
                    fps_out: float) -> np.ndarray:
    """States (T', D) at ``fps_out`` over the span of ``states`` (T, D) at ``fps_in``:
    frame k is at time k / fps_out, for every such time within the input's span."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 2 or states.shape[1] != skeleton.layout.size:
        raise InputError(f"states must be (T, {skeleton.layout.size}), got {states.shape}")
    if fps_in <= 0 or fps_out <= 0:
        raise InputError(f"frame rates must be positive, got {fps_in} and {fps_out}")
    times_in = np.arange(len(states)) / fps_in
    n_out = int(np.floor(times_in[-1] * fps_out + 1e-9)) + 1
    times_out = np.arange(n_out) / fps_out
    out = np.empty((n_out, states.shape[1]))
    for column in range(states.shape[1]):
        out[:, column] = np.interp(times_out, times_in, states[:, column])
    if len(states) < 2:
        return out
    for joint, block in zip(skeleton.joints, skeleton.layout.slices, strict=True):
        rotation = None
        if joint.kind == "free" and not joint.uses_euler():
            rotation = slice(block.start + 3, block.stop)
        elif joint.kind == "ball" and joint.parameterisation == "expmap":
            rotation = block
        if rotation is not None:
            slerp = Slerp(times_in, Rotation.from_rotvec(states[:, rotation]))
            out[:, rotation] = slerp(times_out).as_rotvec()
    return out
