"""Linear blend skinning, shared by the surface models.

Each vertex v has up to S skin slots k, each a joint jᵥₖ, a weight wᵥₖ and a rest
point pᵥₖ (the vertex itself, or where that joint's rest motion put it — see the
pca model): v' = Σₖ wᵥₖ (Rⱼ pᵥₖ + tⱼ), with (Rⱼ, tⱼ) = Gⱼ G⁰ⱼ⁻¹ the joint's rigid
motion from the rest pose.
"""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.body.skeleton import Skeleton


@numba.njit(cache=True, inline="always")
def _add_skinned(out, n, v, w, rotation, translation, j, x, y, z):
    """out[n, v] += w (R[n, j] p + t[n, j]), p = (x, y, z)."""
    for a in range(3):
        out[n, v, a] += w * (rotation[n, j, a, 0] * x + rotation[n, j, a, 1] * y
                             + rotation[n, j, a, 2] * z + translation[n, j, a])


@numba.njit(cache=True)
def skin_kernel(points: np.ndarray, weights: np.ndarray, joints: np.ndarray,
                rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Linear blend skinning: out[n, v] = Σₖ wᵥₖ (R[n, jᵥₖ] pᵥₖ + t[n, jᵥₖ]), with pᵥₖ the
    rest point of vertex v for its k-th joint (V, S, 3)."""
    n_bodies, n_vertices, n_slots = rotation.shape[0], points.shape[0], weights.shape[1]
    out = np.zeros((n_bodies, n_vertices, 3))
    for n in range(n_bodies):
        for v in range(n_vertices):
            for k in range(n_slots):
                w, j = weights[v, k], joints[v, k]
                if w != 0.0:
                    _add_skinned(out, n, v, w, rotation, translation, j, points[v, k, 0],
                                 points[v, k, 1], points[v, k, 2])
    return out


@numba.njit(cache=True, nogil=True)  # the mesh likelihood poses in threads
def skin_shapes_kernel(rest: np.ndarray, slot_offsets: np.ndarray, offset_of: np.ndarray,
                       weights: np.ndarray, joints: np.ndarray, rotation: np.ndarray,
                       translation: np.ndarray) -> np.ndarray:
    """:func:`skin_kernel` of N bodies each of its own rest surface ``rest`` (N, V, 3): the
    rest point of vertex v for its k-th joint is the vertex, moved by
    ``slot_offsets[n, offset_of[v, k]]`` (N, M, 3) where ``offset_of[v, k]`` ≥ 0."""
    n_bodies, n_vertices, n_slots = rest.shape[0], rest.shape[1], weights.shape[1]
    out = np.zeros((n_bodies, n_vertices, 3))
    for n in range(n_bodies):
        for v in range(n_vertices):
            for k in range(n_slots):
                w, j, o = weights[v, k], joints[v, k], offset_of[v, k]
                if w == 0.0:
                    continue
                x, y, z = rest[n, v, 0], rest[n, v, 1], rest[n, v, 2]
                if o >= 0:
                    x += slot_offsets[n, o, 0]
                    y += slot_offsets[n, o, 1]
                    z += slot_offsets[n, o, 2]
                _add_skinned(out, n, v, w, rotation, translation, j, x, y, z)
    return out


def skin_numpy(points: np.ndarray, weights: np.ndarray, joints: np.ndarray,
               rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The readable reference of :func:`skin_kernel` (numpy, one slot at a time)."""
    out = np.zeros((rotation.shape[0], points.shape[0], 3))
    for slot in range(joints.shape[1]):
        j = joints[:, slot]
        moved = np.einsum("nvab,vb->nva", rotation[:, j], points[:, slot]) + translation[:, j]
        out += weights[:, slot, None] * moved
    return out


def joint_motions(skeleton: Skeleton, rest_joints: np.ndarray,
                  states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's rigid motion from the rest pose, as rotations (N, J, 3, 3) and
    translations (N, J, 3): G G⁰⁻¹ x = R (x − j⁰) + g, with −R j⁰ folded into t."""
    transforms, _ = skeleton.forward_kinematics(np.atleast_2d(states))
    return motions_from_rest(transforms, rest_joints)


def motions_from_rest(transforms: np.ndarray, rest_joints: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joint_motions` of world joint transforms (N, J, 4, 4) already posed, the rest
    joints (J, 3) or each body's own (N, J, 3)."""
    rotation = np.ascontiguousarray(transforms[..., :3, :3])
    translation = transforms[..., :3, 3] - np.einsum("...ab,...b->...a", rotation, rest_joints)
    return rotation, np.ascontiguousarray(translation)


def as_homogeneous(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(…, 3, 3) rotations and (…, 3) translations as (…, 4, 4) transforms."""
    out = np.zeros(rotation.shape[:-2] + (4, 4))
    out[..., :3, :3], out[..., :3, 3], out[..., 3, 3] = rotation, translation, 1.0
    return out
