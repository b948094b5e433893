"""Exports of a tracked motion for the tools people already use.

* BVH of the tracked skeleton: Y up and facing +z as BVH tools expect (so the
  rest pose imports upright in Blender), metres, ZXY Euler channels, the root's
  position absolute.
* C3D (ezc3d) of the joint centres as points, millimetres, Z up.
* TRC (OpenSim, Pose2Sim) of virtual markers: the joint centres and points of the
  subject's surface (crown, nose, heels, toes) named after Pose2Sim's HALPE_26 markers
  (:mod:`pfmocap.body.markers`), metres (or mm), Y up.
* (MOT: OpenSim's inverse kinematics of those markers on a scaled OpenSim model, the
  model's own coordinates in degrees: :mod:`pfmocap.osim`, through
  :func:`pfmocap.pipeline.export`.)
* JSON / NPZ of the states, joints, shape and per-frame diagnostics.
* GLB of the animated, skinned subject (:mod:`pfmocap.io.gltf`).

Every file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from pfmocap.body.markers import virtual_markers
from pfmocap.body.skeleton import Skeleton
from pfmocap.errors import InputError
from pfmocap.files import atomic_output, write_npz
from pfmocap.geometry.rotations import Z_UP_TO_Y_UP, matrix_to_euler
from pfmocap.io.bvh import BvhClip, write_bvh

FORMATS = ("bvh", "c3d", "trc", "json", "npz", "glb")  # "mot": pfmocap.pipeline.export
TRC_UNITS = {"m": 1.0, "mm": 1000.0}


def bvh_clip(skeleton: Skeleton, states: np.ndarray, fps: float) -> BvhClip:
    """The tracked motion as a BVH clip of ``skeleton`` (its joints depth-first)."""
    states = np.atleast_2d(states)
    M = Z_UP_TO_Y_UP
    local = skeleton.local_rotations(states)  # (T, J, 3, 3), our axes
    in_bvh = np.einsum("ab,tjbc,dc->tjad", M, local, M)  # M R Mᵀ
    positions = skeleton.joint_positions(states)[:, 0] @ M.T
    columns = [positions]
    channels = []
    for j in range(skeleton.n_joints):
        euler = np.degrees(matrix_to_euler(in_bvh[:, j], "ZXY"))
        if j == 0:
            channels.append(["Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation",
                             "Yrotation"])
        else:
            channels.append(["Zrotation", "Xrotation", "Yrotation"])
        columns.append(euler)
    offsets = skeleton.offsets @ M.T
    offsets[0] = 0.0
    children = set(int(p) for p in skeleton.parents if p >= 0)
    end_sites = [(j, offsets[j] * 0.3) for j in range(skeleton.n_joints) if j not in children]
    return BvhClip(joint_names=list(skeleton.joint_names), parents=skeleton.parents.copy(),
                   offsets=offsets, channels=channels, motion=np.hstack(columns),
                   frame_time=1.0 / fps, scale=1.0, up_axis="y", end_sites=end_sites)


def write_trc(path: str | os.PathLike, positions: np.ndarray, names: list[str], fps: float,
              units: str = "m", rotation: np.ndarray = Z_UP_TO_Y_UP) -> Path:
    """OpenSim/Pose2Sim TRC of marker trajectories (T, M, 3) in metres in pfmocap's world,
    turned by ``rotation`` (default z up → Y up), in ``units`` ("m", OpenSim's default, or
    "mm")."""
    if units not in TRC_UNITS:
        raise InputError(f"TRC units {units!r}: choose one of {', '.join(TRC_UNITS)}")
    positions = np.asarray(positions) @ np.asarray(rotation).T * TRC_UNITS[units]
    T, M = positions.shape[:2]
    path = Path(path)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
             "OrigDataStartFrame\tOrigNumFrames",
             f"{fps:g}\t{fps:g}\t{T}\t{M}\t{units}\t{fps:g}\t1\t{T}",
             "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
             "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, M + 1)), ""]
    digits = 7 if units == "m" else 4
    for t in range(T):
        values = "\t".join(f"{v:.{digits}f}" for v in positions[t].reshape(-1))
        lines.append(f"{t + 1}\t{t / fps:.6f}\t{values}")
    with atomic_output(path) as temporary:
        temporary.write_text("\n".join(lines) + "\n")
    return path


def write_c3d(path: str | os.PathLike, joints: np.ndarray, names: list[str], fps: float) -> Path:
    """C3D (ezc3d): the joint centres as points, mm, Z up."""
    import ezc3d

    joints = np.asarray(joints) * 1000.0
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(fps)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(names)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    points = np.ones((4, len(names), len(joints)))
    points[:3] = np.transpose(joints, (2, 1, 0))
    c3d["data"]["points"] = points
    path = Path(path)
    with atomic_output(path) as temporary:
        c3d.write(str(temporary))
    return path


def write_json(path: str | os.PathLike, saved, fps: float) -> Path:
    """The result's arrays (states, joints, shape, diagnostics) as JSON."""
    data = {k: np.asarray(v).tolist() for k, v in saved.arrays.items()}
    data["fps"] = fps
    with atomic_output(path) as temporary:
        temporary.write_text(json.dumps(data))
    return Path(path)


def export(saved, skeleton: Skeleton, fps: float, fmt: str, path: str | os.PathLike,
           model=None, units: str = "m") -> Path:
    """Write a saved result (:func:`pfmocap.io.results.read_result`) in format ``fmt``
    (``model``, the body model, is needed for "trc" and "glb"; ``units`` are the TRC's).
    The MOT, OpenSim's IK, is :func:`pfmocap.pipeline.export`'s (:mod:`pfmocap.osim`)."""
    if fmt not in FORMATS:
        raise InputError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    states, joints, names = saved.arrays["states"], saved.joints, saved.joint_names
    if fmt == "bvh":
        return write_bvh(bvh_clip(skeleton, states, fps), path)
    if fmt == "c3d":
        return write_c3d(path, joints, names, fps)
    if fmt == "trc":
        markers = virtual_markers(model, saved.arrays["shape"], states)
        return write_trc(path, markers.positions, markers.names, fps, units)
    if fmt == "json":
        return write_json(path, saved, fps)
    if fmt == "glb":
        from pfmocap.io.gltf import write_glb

        if model is None or not hasattr(model, "skin_weights"):
            raise InputError("the GLB export needs the skinned (pca) body model")
        return write_glb(path, model, saved.arrays["shape"], states, fps)
    return write_npz(path, fps=np.array(fps), **saved.arrays)
