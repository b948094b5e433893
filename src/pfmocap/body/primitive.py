"""The primitive body of PARSEC bodytrack: ten conic cylinders with elliptic cross-sections.

Each part hangs from a joint of :func:`pfmocap.body.skeletons.bodytrack`; its
axis is the joint frame's z, with the bottom radius at the joint (z = 0) and
the top radius at z = length (negative for the arms, as in the reference), and
its cross-section is the circle of that radius scaled by (x-scale, y-scale).

β (58,) = the 10 parts' (bottom radius, top radius, x-scale, y-scale), then the
18 lengths — radii and lengths in metres; the model's own file, bodytrack's
``BodyShapeParameters.txt``, holds the same in millimetres (:func:`read_body_shape`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from pfmocap.body.model import BodyModel, GaussianShapePrior, ellipse_perimeter
from pfmocap.body.skeleton import Skeleton
from pfmocap.body.skeletons import bodytrack
from pfmocap.errors import InputError
from pfmocap.files import read_number_rows

PART_NAMES = ("torso", "l_thigh", "l_shin", "r_thigh", "r_shin", "l_upper_arm", "l_forearm",
              "r_upper_arm", "r_forearm", "head")

#: (joint the part hangs from, index of its length, sign of its axis), in part order.
PART_PLACEMENT = (("pelvis", 0, 1.0), ("l_hip", 2, 1.0), ("l_knee", 3, 1.0), ("r_hip", 6, 1.0),
                  ("r_knee", 7, 1.0), ("l_shoulder", 10, -1.0), ("l_elbow", 11, -1.0),
                  ("r_shoulder", 14, -1.0), ("r_elbow", 15, -1.0), ("head", 17, 1.0))
N_SHAPE = 58
PRIOR_RELATIVE_SD = 0.1  # a subject's parts within about ±10 % of the file's


@dataclass(frozen=True)
class BodytrackShape:
    """The primitive body of bodytrack: ``parts`` (10, 4) and ``lengths`` (18,), millimetres."""

    parts: np.ndarray
    lengths: np.ndarray


def read_body_shape(path: str | os.PathLike) -> BodytrackShape:
    """Read ``BodyShapeParameters.txt``: 40 part parameters, then 18 lengths."""
    path, rows = read_number_rows(path, "bodytrack body shape")
    values = np.array([v for row in rows for v in row])
    if values.size != 58:
        raise InputError(f"{path}: expected 58 numbers (10 parts × 4, then 18 lengths), "
                         f"found {values.size}")
    return BodytrackShape(parts=values[:40].reshape(10, 4), lengths=values[40:])


def split_shape(beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parts (10, 4) and lengths (18,) of β."""
    return beta[:40].reshape(10, 4), beta[40:]


class PrimitiveBodyModel(BodyModel):
    """bodytrack's ten elliptic conic cylinders on its 31-DOF skeleton."""

    name = "bodytrack"

    def __init__(self, default_beta: np.ndarray, segments: int = 16) -> None:
        default_beta = np.asarray(default_beta, dtype=np.float64)
        sd = np.maximum(PRIOR_RELATIVE_SD * np.abs(default_beta), 1e-4)
        self.shape_prior = GaussianShapePrior(default_beta, sd)
        self.segments = int(segments)
        self.skeleton = self.skeleton_for(default_beta)
        self._faces = self._build_faces()
        joint_of_part = [self.skeleton.joint_index(joint) for joint, _, _ in PART_PLACEMENT]
        self.vertex_joint = np.repeat(joint_of_part, self._vertices_per_part)

    @classmethod
    def from_file(cls, path: str | os.PathLike, segments: int = 16) -> PrimitiveBodyModel:
        """The model of a ``BodyShapeParameters.txt`` (millimetres → metres)."""
        shape = read_body_shape(path)
        parts = shape.parts.copy()
        parts[:, :2] /= 1000.0
        return cls(np.concatenate([parts.reshape(-1), shape.lengths / 1000.0]), segments)

    @property
    def n_shape(self) -> int:
        return N_SHAPE

    @property
    def _vertices_per_part(self) -> int:
        return 2 * self.segments + 2

    @property
    def faces(self) -> np.ndarray:
        return self._faces

    def skeleton_for(self, beta: np.ndarray) -> Skeleton:
        _, lengths = split_shape(self.check_shape(beta))
        return bodytrack(lengths * 1000.0)

    def local_vertices(self, beta: np.ndarray) -> np.ndarray:
        """Every part's vertices (V, 3) in its joint's frame: two rings, then two cap centres."""
        parts, lengths = split_shape(self.check_shape(beta))
        phi = 2 * np.pi * np.arange(self.segments) / self.segments
        blocks = []
        for (bottom, top, sx, sy), (_, length_index, sign) in zip(parts, PART_PLACEMENT,
                                                                  strict=True):
            length = sign * lengths[length_index]
            rings = [np.stack([r * sx * np.cos(phi), r * sy * np.sin(phi), np.full_like(phi, z)],
                              axis=1) for r, z in ((bottom, 0.0), (top, length))]
            blocks += rings + [np.array([[0.0, 0.0, 0.0], [0.0, 0.0, length]])]
        return np.concatenate(blocks)

    def _build_faces(self) -> np.ndarray:
        k = self.segments
        faces = []
        for part, (_, _, sign) in enumerate(PART_PLACEMENT):
            base = part * self._vertices_per_part
            bottom, top, bottom_cap, top_cap = base, base + k, base + 2 * k, base + 2 * k + 1
            part_faces = []
            for i in range(k):
                j = (i + 1) % k
                part_faces += [(bottom + i, bottom + j, top + j), (bottom + i, top + j, top + i),
                               (bottom_cap, bottom + j, bottom + i), (top_cap, top + i, top + j)]
            part_faces = np.array(part_faces)
            faces.append(part_faces if sign > 0 else part_faces[:, ::-1])
        return np.concatenate(faces)

    def vertices(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        transforms, _ = self.skeleton_for(beta).forward_kinematics(np.atleast_2d(states))
        local = self.local_vertices(beta)
        k = self._vertices_per_part
        out = np.empty((transforms.shape[0], local.shape[0], 3))
        for part, joint in enumerate(self.vertex_joint[::k]):  # one rigid frame per part
            block = slice(part * k, (part + 1) * k)
            frame = transforms[:, joint]
            out[:, block] = local[block] @ np.swapaxes(frame[:, :3, :3], 1, 2) \
                + frame[:, None, :3, 3]
        return out

    def ring_chain(self, beta: np.ndarray, directions: int = 12):
        """Each conic cylinder as one frustum between its end ellipses, for fast silhouettes."""
        from pfmocap.body.rings import RingChain

        parts, lengths = split_shape(self.check_shape(beta))
        phi = 2 * np.pi * np.arange(directions) / directions
        joints, rings, centres = [], [], []
        for (bottom, top, sx, sy), (joint, index, sign) in zip(parts, PART_PLACEMENT,
                                                               strict=True):
            length = sign * lengths[index]
            joints.append(self.skeleton.joint_index(joint))
            rings.append([np.stack([r * sx * np.cos(phi), r * sy * np.sin(phi),
                                    np.full_like(phi, z)], axis=1)
                          for r, z in ((bottom, 0.0), (top, length))])
            centres.append([(0.0, 0.0, 0.0), (0.0, 0.0, length)])
        return RingChain(np.array(joints), np.array(rings), np.array(centres))

    def measurements(self, beta: np.ndarray) -> dict[str, float]:
        parts, L = split_shape(self.check_shape(beta))
        torso_bottom, torso_top, sx, sy = parts[0]
        thigh_radius, _, thigh_sx, thigh_sy = parts[1]
        legs = 0.5 * ((L[2] + L[3]) + (L[6] + L[7]))
        return {
            "height": float(legs + L[0] + L[17]),
            "torso": float(L[0]), "head": float(L[17]),
            "thigh": float(0.5 * (L[2] + L[6])), "shin": float(0.5 * (L[3] + L[7])),
            "upper_arm": float(0.5 * (L[10] + L[14])), "forearm": float(0.5 * (L[11] + L[15])),
            "chest_girth": float(ellipse_perimeter(torso_top * sx, torso_top * sy)),
            "hip_girth": float(ellipse_perimeter(torso_bottom * sx, torso_bottom * sy)),
            "waist_girth": float(ellipse_perimeter(0.5 * (torso_bottom + torso_top) * sx,
                                                   0.5 * (torso_bottom + torso_top) * sy)),
            "thigh_girth": float(ellipse_perimeter(thigh_radius * thigh_sx,
                                                   thigh_radius * thigh_sy)),
        }


__all__ = ["PART_NAMES", "PART_PLACEMENT", "BodytrackShape", "PrimitiveBodyModel",
           "read_body_shape"]
