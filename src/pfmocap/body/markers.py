"""Virtual markers on the tracked body: joint centres and points of the subject's surface,
named after Pose2Sim's HALPE_26 markers where such a point exists (so OpenSim's marker
sets and Pose2Sim's scaling set-ups find them), in the same CamelCase otherwise.

    markers = virtual_markers(model, beta, states)   # VirtualMarkers: names, (T, M, 3) m

The surface markers are vertices of the subject's rest surface, picked by where they lie
at rest (T-pose, facing −y, left +x, z up) on the part of the body whose bone passes
nearest: ``Head`` the crown (the highest point of the head), ``Nose`` the foremost point
of the head's midline, ``LHeel`` the hindmost point of the foot below the ankle,
``LBigToe`` and ``LSmallToe`` the medial and lateral ends of the foot's front. They move
with the skinned surface. ``Hip`` is the midpoint of the hip joints, as HALPE_26 has it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfmocap.body.skeleton import Skeleton

#: pfmocap's joints under the HALPE_26 name of the same point, or a name in its style.
JOINT_MARKERS = {
    "pelvis": "Pelvis", "spine": "Spine", "thorax": "Thorax", "neck": "Neck",
    "head": "SkullBase",
    "l_clavicle": "LClavicle", "l_shoulder": "LShoulder", "l_elbow": "LElbow",
    "l_wrist": "LWrist", "r_clavicle": "RClavicle", "r_shoulder": "RShoulder",
    "r_elbow": "RElbow", "r_wrist": "RWrist",
    "l_hip": "LHip", "l_knee": "LKnee", "l_ankle": "LAnkle", "l_toe": "LToe",
    "r_hip": "RHip", "r_knee": "RKnee", "r_ankle": "RAnkle", "r_toe": "RToe",
}
#: Points of the surface, found on the rest surface (see the module's docstring).
SURFACE_MARKERS = ("Head", "Nose", "LHeel", "LBigToe", "LSmallToe", "RHeel", "RBigToe",
                   "RSmallToe")
TOE_REACH = 0.02  # m behind the foot's foremost point that still counts as its front


@dataclass(frozen=True)
class VirtualMarkers:
    """Marker names and their trajectories (T, M, 3), metres, z up."""

    names: list[str]
    positions: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        return self.positions[:, self.names.index(name)]


def joint_marker_names(skeleton: Skeleton) -> list[str]:
    """The markers' names of the skeleton's joints (a joint pfmocap names otherwise keeps
    its own name)."""
    return [JOINT_MARKERS.get(name, name) for name in skeleton.joint_names]


def virtual_markers(model, beta: np.ndarray, states: np.ndarray) -> VirtualMarkers:
    """The joint centres, ``Hip``, and — where the model has a surface — the surface
    markers, for every state (T, D)."""
    states = np.atleast_2d(states)
    skeleton = model.skeleton_for(beta)
    joints = skeleton.joint_positions(states)
    names = joint_marker_names(skeleton)
    columns = [joints]
    index = skeleton.joint_index
    if "l_hip" in skeleton.joint_names and "r_hip" in skeleton.joint_names:
        names.append("Hip")
        columns.append(0.5 * (joints[:, index("l_hip")] + joints[:, index("r_hip")])[:, None])
    if hasattr(model, "rest_vertices") and hasattr(model, "vertices"):
        chosen = surface_vertices(model.rest_vertices(beta), skeleton)
        if chosen:
            names.extend(chosen)
            columns.append(model.vertices(beta, states)[:, list(chosen.values())])
    return VirtualMarkers(names=names, positions=np.concatenate(columns, axis=1))


def surface_vertices(rest_vertices: np.ndarray, skeleton: Skeleton) -> dict[str, int]:
    """The vertex of each surface marker the rest surface has (its parts found by the
    nearest bone), by name."""
    from pfmocap.body.needle import nearest_segment_owners

    v = np.asarray(rest_vertices, dtype=np.float64)
    owner = nearest_segment_owners(v, skeleton)
    joints = skeleton.joint_positions(skeleton.rest_state(1))[0]
    names = skeleton.joint_names
    chosen: dict[str, int] = {}

    def part(*joint_names: str) -> np.ndarray:
        wanted = [names.index(n) for n in joint_names if n in names]
        return np.flatnonzero(np.isin(owner, wanted))

    head = part("head")
    if len(head):
        chosen["Head"] = int(head[np.argmax(v[head, 2])])
        centre = joints[names.index("head"), 0]
        midline = head[np.abs(v[head, 0] - centre) < 0.015]
        if len(midline):
            chosen["Nose"] = int(midline[np.argmin(v[midline, 1])])
    for side, outward in (("l", 1.0), ("r", -1.0)):
        ankle, toe = f"{side}_ankle", f"{side}_toe"
        foot = part(ankle, toe)
        if not len(foot) or ankle not in names:
            continue
        below = foot[v[foot, 2] < joints[names.index(ankle), 2]]
        prefix = side.upper()
        if len(below):
            chosen[f"{prefix}Heel"] = int(below[np.argmax(v[below, 1])])
        front = foot[v[foot, 1] < v[foot, 1].min() + TOE_REACH]
        lateral = outward * v[front, 0]
        chosen[f"{prefix}BigToe"] = int(front[np.argmin(lateral)])
        chosen[f"{prefix}SmallToe"] = int(front[np.argmax(lateral)])
    return chosen
