"""The motion model's optional self-intersection check: limbs through the torso, and
one leg through the other.

The torso is an elliptic cylinder from the pelvis to the neck, its cross-section's
half-axes a fraction of the shoulder width (side to side, ``TORSO_WIDTH``) and of
that again (front to back, ``TORSO_DEPTH``): a pose intersects itself when a point
of an arm's bones (the elbow, the wrist and the bones' midpoints) lies inside it,
or when the two thighs or the two shins come closer than ``LEG_GAP`` of the
subject's hip width. Poses that do are penalised by ``PENALTY`` in log-likelihood,
which under annealing (weights ∝ exp(β ℓ)) removes them without emptying the
particle set when every particle collides.
"""

from __future__ import annotations

import numpy as np

from pfmocap.body.skeleton import Skeleton
from pfmocap.body.skeletons import LEFT_ARM, LEFT_LEG, RIGHT_ARM, RIGHT_LEG
from pfmocap.errors import InputError

TORSO_WIDTH = 0.25  # half-axis side to side, × shoulder width: well inside the body (a
# waist is ~0.35 of it; 0.35 flagged 4 % of 131_03, a forearm resting on the hip)
TORSO_DEPTH = 0.6  # half-axis front to back, × the side-to-side one
LEG_GAP = 0.5  # closest allowed thigh–thigh or shin–shin distance, × hip width
PENALTY = 100.0  # log-likelihood taken off a colliding pose
#: the arms' upper and lower segments, and the legs' thighs and shins side by side
ARMS = tuple(arm[k:k + 2] for arm in (LEFT_ARM, RIGHT_ARM) for k in (1, 2))
LEGS = tuple((LEFT_LEG[k:k + 2], RIGHT_LEG[k:k + 2]) for k in (0, 1))


class SelfIntersection:
    """Which poses of ``skeleton`` put a limb through the body (see the module)."""

    def __init__(self, skeleton: Skeleton) -> None:
        names = skeleton.joint_names
        needed = {"pelvis", "neck", "l_shoulder", "r_shoulder", "l_hip", "r_hip"}
        needed |= {j for bone in ARMS for j in bone}
        needed |= {j for pair in LEGS for bone in pair for j in bone}
        missing = sorted(needed - set(names))
        if missing:
            raise InputError(f"the self-intersection check needs the joints {', '.join(missing)}")
        self.skeleton = skeleton
        self.index = {name: names.index(name) for name in needed}
        rest = skeleton.joint_positions(skeleton.rest_state()[None])[0]
        shoulders = np.linalg.norm(rest[self.index["l_shoulder"]] - rest[self.index["r_shoulder"]])
        hips = np.linalg.norm(rest[self.index["l_hip"]] - rest[self.index["r_hip"]])
        self.width = TORSO_WIDTH * shoulders
        self.depth = TORSO_DEPTH * self.width
        self.leg_gap = LEG_GAP * hips

    def collides(self, states: np.ndarray) -> np.ndarray:
        """(N,) True where the pose of a state (N, D) intersects itself."""
        return self.collides_joints(self.skeleton.joint_positions(np.atleast_2d(states)))

    def collides_joints(self, joints: np.ndarray) -> np.ndarray:
        """(N,) True where joint positions (N, J, 3) put a limb through the body."""
        j = self.index
        pelvis, neck = joints[:, j["pelvis"]], joints[:, j["neck"]]
        axis = neck - pelvis
        length = np.linalg.norm(axis, axis=-1, keepdims=True)
        up = axis / np.maximum(length, 1e-9)
        side = joints[:, j["l_shoulder"]] - joints[:, j["r_shoulder"]]
        side -= np.sum(side * up, axis=-1, keepdims=True) * up
        side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-9)
        front = np.cross(up, side)
        points = []
        for a, b in ARMS:
            points += [joints[:, j[b]], 0.5 * (joints[:, j[a]] + joints[:, j[b]])]
        relative = np.stack(points, axis=1) - pelvis[:, None]  # (N, P, 3)
        height = np.einsum("npc,nc->np", relative, up)
        across = np.einsum("npc,nc->np", relative, side) / self.width
        ahead = np.einsum("npc,nc->np", relative, front) / self.depth
        inside = (height > 0) & (height < length) & (across ** 2 + ahead ** 2 < 1.0)
        crossing = np.zeros(len(joints), dtype=bool)
        for (a1, b1), (a2, b2) in LEGS:
            gap = segment_distance(joints[:, j[a1]], joints[:, j[b1]],
                                   joints[:, j[a2]], joints[:, j[b2]])
            crossing |= gap < self.leg_gap
        return inside.any(axis=1) | crossing

    def penalty(self, states: np.ndarray) -> np.ndarray:
        """(N,) log-likelihood to add: −PENALTY where a pose collides, else 0."""
        return np.where(self.collides(states), -PENALTY, 0.0)


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray,
                     q1: np.ndarray) -> np.ndarray:
    """Closest distance (N,) between segments p0–p1 and q0–q1 (each (N, 3))."""
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    a, b, c = np.sum(u * u, -1), np.sum(u * v, -1), np.sum(v * v, -1)
    d, e = np.sum(u * w, -1), np.sum(v * w, -1)
    denominator = np.maximum(a * c - b * b, 1e-12)
    s = np.clip((b * e - c * d) / denominator, 0.0, 1.0)  # on p, for the infinite lines
    t = np.clip((b * s + e) / np.maximum(c, 1e-12), 0.0, 1.0)  # best on q for that s
    s = np.clip((b * t - d) / np.maximum(a, 1e-12), 0.0, 1.0)  # and back
    return np.linalg.norm(p0 + s[:, None] * u - q0 - t[:, None] * v, axis=-1)
