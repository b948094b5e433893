"""Compiled forward kinematics: every pose, every joint, in one numba pass.

The readable reference is :meth:`pfmocap.body.skeleton.Skeleton.forward_kinematics_numpy`;
this kernel must agree with it to rounding (tested).
"""

from __future__ import annotations

import numba
import numpy as np

FREE, FREE_EULER, EULER, BALL_EXPMAP, HINGE, FIXED = range(6)


@numba.njit(cache=True, inline="always")
def _expmap(v0: float, v1: float, v2: float, out: np.ndarray) -> None:
    theta2 = v0 * v0 + v1 * v1 + v2 * v2
    if theta2 < 1e-8:
        a, b, c = 1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0, 1.0 - theta2 / 2.0
    else:
        theta = np.sqrt(theta2)
        a, b, c = np.sin(theta) / theta, (1.0 - np.cos(theta)) / theta2, np.cos(theta)
    out[0, 0] = c + b * v0 * v0
    out[0, 1] = b * v0 * v1 - a * v2
    out[0, 2] = b * v0 * v2 + a * v1
    out[1, 0] = b * v1 * v0 + a * v2
    out[1, 1] = c + b * v1 * v1
    out[1, 2] = b * v1 * v2 - a * v0
    out[2, 0] = b * v2 * v0 - a * v1
    out[2, 1] = b * v2 * v1 + a * v0
    out[2, 2] = c + b * v2 * v2


@numba.njit(cache=True, inline="always")
def _times_elementary(M: np.ndarray, axis: int, angle: float) -> None:
    """M ← M · R_axis(angle), in place."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    for r in range(3):
        mi, mj = M[r, i], M[r, j]
        M[r, i] = c * mi + s * mj
        M[r, j] = -s * mi + c * mj


@numba.njit(cache=True, inline="always")
def pose_frames(x: np.ndarray, parents: np.ndarray, offsets: np.ndarray, kinds: np.ndarray,
                starts: np.ndarray, orders: np.ndarray, factor_dofs: np.ndarray,
                factor_signs: np.ndarray, n_factors: np.ndarray, hinge_axes: np.ndarray,
                rest: np.ndarray, has_rest: np.ndarray, R: np.ndarray, t: np.ndarray,
                L: np.ndarray, M: np.ndarray) -> None:
    """Fill R (J, 3, 3) and t (J, 3) with every joint's world rotation and position for
    one state ``x`` (L, M: 3 × 3 scratch).

    Joint j's frame is parent · T(offset) · C · R(q): C the constant rest rotation,
    R(q) its DOF rotation (an exponential map, a hinge, or a product of signed
    elementary rotations R_{orders[k]}(sign_k · q[factor_dofs[k]])).
    """
    for j in range(parents.size):
        kind, s = kinds[j], starts[j]
        if kind == FREE:
            _expmap(x[s + 3], x[s + 4], x[s + 5], L)
        elif kind == BALL_EXPMAP:
            _expmap(x[s], x[s + 1], x[s + 2], L)
        elif kind == HINGE:
            _expmap(hinge_axes[j, 0] * x[s], hinge_axes[j, 1] * x[s],
                    hinge_axes[j, 2] * x[s], L)
        else:
            for a in range(3):
                for b in range(3):
                    L[a, b] = 1.0 if a == b else 0.0
            for k in range(n_factors[j]):
                angle = factor_signs[j, k] * x[s + factor_dofs[j, k]]
                _times_elementary(L, orders[j, k], angle)
        if has_rest[j]:
            for a in range(3):
                for b in range(3):
                    M[a, b] = rest[j, a, 0] * L[0, b] + rest[j, a, 1] * L[1, b] \
                        + rest[j, a, 2] * L[2, b]
            for a in range(3):
                for b in range(3):
                    L[a, b] = M[a, b]
        p = parents[j]
        if p < 0:
            for a in range(3):
                t[j, a] = offsets[j, a] + x[s + a]
                for b in range(3):
                    R[j, a, b] = L[a, b]
        else:
            for a in range(3):
                t[j, a] = (t[p, a] + R[p, a, 0] * offsets[j, 0] + R[p, a, 1] * offsets[j, 1]
                           + R[p, a, 2] * offsets[j, 2])
                for b in range(3):
                    R[j, a, b] = R[p, a, 0] * L[0, b] + R[p, a, 1] * L[1, b] \
                        + R[p, a, 2] * L[2, b]


@numba.njit(cache=True, nogil=True)  # the mesh likelihood poses shapes in threads
def forward_kinematics_kernel(states: np.ndarray, parents: np.ndarray, offsets: np.ndarray,
                              kinds: np.ndarray, starts: np.ndarray, orders: np.ndarray,
                              factor_dofs: np.ndarray, factor_signs: np.ndarray,
                              n_factors: np.ndarray, hinge_axes: np.ndarray,
                              rest: np.ndarray, has_rest: np.ndarray,
                              transforms: np.ndarray) -> None:
    """Fill transforms (N, J, 4, 4) with the world transform of every joint of every pose
    (:func:`pose_frames`, pose by pose)."""
    n_joints = parents.size
    R = np.empty((n_joints, 3, 3))
    t = np.empty((n_joints, 3))
    L = np.empty((3, 3))
    M = np.empty((3, 3))
    for n in range(states.shape[0]):
        pose_frames(states[n], parents, offsets, kinds, starts, orders, factor_dofs,
                    factor_signs, n_factors, hinge_axes, rest, has_rest, R, t, L, M)
        for j in range(n_joints):
            out = transforms[n, j]
            for a in range(3):
                for b in range(3):
                    out[a, b] = R[j, a, b]
                out[a, 3] = t[j, a]
                out[3, a] = 0.0
            out[3, 3] = 1.0
