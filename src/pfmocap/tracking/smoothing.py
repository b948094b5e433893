"""Offline smoothing of a tracked sequence: a Rauch–Tung–Striebel smoother per DOF.

Each DOF, measured in units of its :data:`~pfmocap.tracking.motion.RATES` entry
(so that a metre of the root and six radians of an elbow weigh alike), is a
constant-velocity process driven by white acceleration of spectral density
``acceleration`` (per s³) and observed by the tracker's per-frame estimate
with standard deviation ``observation_sd`` (s). Every DOF then has the same
linear-Gaussian model, smoothed apart by :class:`pfmocap.smc.KalmanFilter`.
Angles are unwrapped first and rotation vectors kept on the side nearest the
previous frame's (the same rotation turned the other way past π), then put back
within π after smoothing, so the smoother never averages across a wrap. Where the
track itself jumps — a joint moving more than :data:`JUMP` seconds of its rate in
one frame, as when the tracker finds a lost arm again — that joint's series is
smoothed in pieces on either side rather than smeared across. The result is
clipped to the joint limits.

Why not the particle smoother of :mod:`pfmocap.smc`: with the sharp likelihood
the tracker's weights are nearly degenerate and FFBSm / FFBSi returned paths
jerkier than the filtered means (design notes); smoothing the filtered means cut
the error by 0.4–1.2 mm on the 2-s benchmark's clips instead.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pfmocap.body.skeleton import Skeleton
from pfmocap.errors import InputError
from pfmocap.geometry.rotations import reparameterise_expmap
from pfmocap.smc.kalman import KalmanFilter
from pfmocap.tracking.motion import noise_scales

#: measured on 2 s of two clean clips (01_01, walk 020; design notes)
OBSERVATION_SD = 0.04  # s: 4 cm of the root, 0.24 rad of an elbow
ACCELERATION = 10.0    # per s³: (m/s²)² s for the root's translation
#: a step between frames this many seconds of a DOF's rate or more is a jump in the track
#: (6 observation σ; a shoulder's 1 rad, the root's 0.25 m)
JUMP = 0.25


def smooth_series(values: np.ndarray, fps: float, observation_sd: float = OBSERVATION_SD,
                  acceleration: float = ACCELERATION,
                  breaks: np.ndarray | None = None) -> np.ndarray:
    """RTS-smoothed columns of ``values`` (T, D), each a constant-velocity process
    [position, velocity] observed in its position (:class:`pfmocap.smc.KalmanFilter`).
    ``breaks`` (T, D), True where column d starts afresh at frame t: the pieces between
    are smoothed apart."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or len(values) == 0:
        raise InputError(f"smoothing needs values (T, D), got shape {values.shape}")
    if breaks is not None and np.shape(breaks) != values.shape:
        raise InputError(f"breaks must have the values' shape {values.shape}, got "
                         f"{np.shape(breaks)}")
    if fps <= 0 or observation_sd <= 0 or acceleration <= 0:
        raise InputError(f"fps, observation_sd and acceleration must be positive, got "
                         f"{fps}, {observation_sd}, {acceleration}")
    dt = 1.0 / fps
    F = [[1.0, dt], [0.0, 1.0]]
    Q = acceleration * np.array([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]])
    R = observation_sd ** 2
    P0 = np.diag([R, 1e2 * R / dt ** 2])  # the first frame: velocity all but unknown
    smoothed = np.empty_like(values)
    for column in range(values.shape[1]):
        starts = [0] if breaks is None else sorted({0, *np.flatnonzero(breaks[:, column])})
        for start, stop in zip(starts, [*starts[1:], len(values)], strict=True):
            series = values[start:stop, column]
            filtered = KalmanFilter(F, Q, [[1.0, 0.0]], [[R]], [series[0], 0.0], P0).run(
                series[:, None])
            smoothed[start:stop, column] = filtered.smooth()[0][:, 0]
    return smoothed


def continuous_rotation_vectors(vectors: np.ndarray) -> np.ndarray:
    """Rotation vectors (T, 3), each replaced where that is nearer the previous one by
    the same rotation the other way round, v (1 − 2π / |v|)."""
    out = np.array(vectors, dtype=float)
    for t in range(1, len(out)):
        norm = np.linalg.norm(out[t])
        if norm > 1e-9:
            other = out[t] * (1.0 - 2.0 * np.pi / norm)
            if np.linalg.norm(other - out[t - 1]) < np.linalg.norm(out[t] - out[t - 1]):
                out[t] = other
    return out


def smooth_states(skeleton: Skeleton, states: np.ndarray, fps: float,
                  observation_sd: float = OBSERVATION_SD,
                  acceleration: float = ACCELERATION, jump: float = JUMP) -> np.ndarray:
    """The tracked states (T, D) of ``skeleton`` at ``fps``, smoothed offline."""
    states = np.asarray(states, dtype=float)
    layout = skeleton.layout
    if states.ndim != 2 or states.shape[1] != layout.size:
        raise InputError(f"smoothing needs states (T, {layout.size}), got shape {states.shape}")
    prepared = states.copy()
    angles = np.ones(layout.size, dtype=bool)
    rotation_vectors = []  # the first column of each
    blocks = []  # the columns of each joint and, apart, the root's translation
    for joint, block in zip(skeleton.joints, skeleton.layout.slices, strict=True):
        first = block.start
        if joint.kind == "free":
            angles[first:first + 3] = False  # the root's translation
            blocks.append(slice(first, first + 3))
            first += 3
        blocks.append(slice(first, block.stop))
        if joint.kind in ("free", "ball") and not joint.uses_euler():  # a rotation vector
            prepared[:, first:first + 3] = continuous_rotation_vectors(
                prepared[:, first:first + 3])
            angles[first:first + 3] = False
            rotation_vectors.append(first)
    prepared[:, angles] = np.unwrap(prepared[:, angles], axis=0)
    scale = noise_scales(skeleton, fps) * fps  # each DOF's rate
    scaled = prepared / scale
    breaks = np.zeros(states.shape, dtype=bool)
    steps = np.abs(np.diff(scaled, axis=0)) >= jump
    for block in blocks:
        breaks[1:, block] = steps[:, block].any(axis=1, keepdims=True)
    smoothed = smooth_series(scaled, fps, observation_sd, acceleration, breaks) * scale
    for first in rotation_vectors:
        smoothed[:, first:first + 3] = reparameterise_expmap(smoothed[:, first:first + 3])
    return layout.clip(smoothed)


def smooth_result(result, skeleton: Skeleton, fps: float,
                  observation_sd: float = OBSERVATION_SD,
                  acceleration: float = ACCELERATION):
    """A :class:`~pfmocap.tracking.TrackResult` whose ``states`` and ``joints`` are smoothed
    offline (:func:`smooth_states`), the tracker's own kept as ``filtered_states`` and
    ``filtered_joints``; the settings record the smoother's."""
    states = smooth_states(skeleton, result.states, fps, observation_sd, acceleration)
    settings = {**result.settings, "smoothing": {"observation_sd": observation_sd,
                                                 "acceleration": acceleration}}
    return replace(result, states=states, joints=skeleton.joint_positions(states),
                   filtered_states=result.states, filtered_joints=result.joints,
                   settings=settings)
