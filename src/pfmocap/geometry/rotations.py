"""Batched rotation conversions: Euler angles, exponential map, axis-angle, quaternions.

Every function takes arrays of any leading shape: ``(..., 3)`` vectors,
``(..., 4)`` quaternions ``(w, x, y, z)``, ``(..., 3, 3)`` matrices. Rotation
matrices act on column vectors (x' = R x). Euler-angle orders follow
``scipy.spatial.transform.Rotation``: three letters from x, y, z, upper case
for intrinsic rotations (about the moving axes, "ZXY"), lower case for
extrinsic ones (about the fixed axes, "zxy"); all 12 sequences (6 Tait–Bryan,
6 proper Euler) are allowed.
"""

from __future__ import annotations

import numpy as np

from pfmocap.errors import InputError

#: ours (z up, facing −y) → BVH's and glTF's (y up, facing +z): (x, y, z) ↦ (x, z, −y)
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
_SMALL_ANGLE = 1e-4  # below this θ the Taylor series replace sin θ / θ and friends
_GIMBAL_TOLERANCE = 1e-9  # |cos β| (Tait–Bryan) or |sin β| (proper) below this: locked


def _vectors(v: np.ndarray, size: int, name: str) -> np.ndarray:
    arr = np.asarray(v, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise InputError(f"{name} must have shape (..., {size}), got {arr.shape}")
    return arr


def _matrices(R: np.ndarray) -> np.ndarray:
    arr = np.asarray(R, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (3, 3):
        raise InputError(f"rotation matrices must have shape (..., 3, 3), got {arr.shape}")
    return arr


def _parse_order(order: str) -> tuple[list[int], bool]:
    """Axis indices of an Euler sequence and whether it is intrinsic."""
    if (not isinstance(order, str) or len(order) != 3 or not (order.isupper() or order.islower())
            or order.lower().strip("xyz") or order[0].lower() == order[1].lower()
            or order[1].lower() == order[2].lower()):
        raise InputError(
            f"Euler order must be three axes from xyz, all upper case (intrinsic) or all "
            f"lower case (extrinsic), with no axis twice in a row; got {order!r}")
    return [_AXIS_INDEX[c] for c in order.lower()], order.isupper()


def elementary_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Matrices (..., 3, 3) of rotations by ``angle`` about coordinate axis 0, 1 or 2."""
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def euler_to_matrix(angles: np.ndarray, order: str) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from Euler angles (..., 3) in radians.

    Intrinsic "ABC" is R_A(a) R_B(b) R_C(c); extrinsic "abc" is R_c(c) R_b(b) R_a(a).
    """
    axes, intrinsic = _parse_order(order)
    angles = _vectors(angles, 3, "Euler angles")
    factors = [elementary_rotation(axis, angles[..., k]) for k, axis in enumerate(axes)]
    if not intrinsic:
        factors.reverse()
    return factors[0] @ factors[1] @ factors[2]


def _intrinsic_angles(R: np.ndarray, i: int, j: int, k: int) -> np.ndarray:
    """Angles (α, β, γ) with R = R_i(α) R_j(β) R_k(γ); γ = 0 at gimbal lock."""
    if i != k:  # Tait–Bryan
        sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
        cos_beta = np.hypot(R[..., i, i], R[..., i, j])  # |cos β| from the first row
        beta = np.arctan2(sign * R[..., i, k], cos_beta)
        alpha = np.arctan2(-sign * R[..., j, k], R[..., k, k])
        gamma = np.arctan2(-sign * R[..., i, j], R[..., i, i])
        locked = cos_beta < _GIMBAL_TOLERANCE
        if np.any(locked):
            alpha = np.where(locked, np.arctan2(sign * R[..., k, j], R[..., j, j]), alpha)
            gamma = np.where(locked, 0.0, gamma)
    else:  # proper Euler: i, j, then the remaining axis m
        m = 3 - i - j
        sign = 1.0 if (i, j, m) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
        sin_beta = np.hypot(R[..., i, j], R[..., i, m])
        beta = np.arctan2(sin_beta, R[..., i, i])
        alpha = np.arctan2(R[..., j, i], -sign * R[..., m, i])
        gamma = np.arctan2(R[..., i, j], sign * R[..., i, m])
        locked = sin_beta < _GIMBAL_TOLERANCE
        if np.any(locked):
            alpha = np.where(locked, np.arctan2(sign * R[..., m, j], R[..., j, j]), alpha)
            gamma = np.where(locked, 0.0, gamma)
    return np.stack([alpha, beta, gamma], axis=-1)


def matrix_to_euler(R: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (..., 3) of rotation matrices, scipy's ranges and conventions.

    The first and last angles lie in (-π, π], the middle one in [-π/2, π/2]
    (Tait–Bryan) or [0, π] (proper Euler). At gimbal lock (middle angle at the
    end of its range) only the sum or difference of the outer angles is
    defined: the angle of the *last rotation applied about the moving axes* is
    set to 0 — the third angle for intrinsic orders, the first for extrinsic —
    and the result still reproduces R.
    """
    axes, intrinsic = _parse_order(order)
    R = _matrices(R)
    if intrinsic:
        return _intrinsic_angles(R, *axes)
    # extrinsic "abc" with (a, b, c) is intrinsic "CBA" with (c, b, a)
    return _intrinsic_angles(R, *axes[::-1])[..., ::-1]


def _sinc_terms(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sin θ / θ and (1 - cos θ) / θ², with Taylor series near θ = 0."""
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    t2 = theta * theta
    a = np.where(small, 1.0 - t2 / 6.0 + t2 * t2 / 120.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - np.cos(safe)) / (safe * safe))
    return a, b


def _skew(v: np.ndarray) -> np.ndarray:
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -v[..., 2], v[..., 1]
    K[..., 1, 0], K[..., 1, 2] = v[..., 2], -v[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -v[..., 1], v[..., 0]
    return K


def expmap_to_matrix(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of exponential-map vectors (rotation vectors) (..., 3).

    Rodrigues' formula R = I + (sin θ/θ) K + ((1 - cos θ)/θ²) K², θ = |v|, K = [v]×.
    """
    v = _vectors(v, 3, "exponential-map vectors")
    a, b = _sinc_terms(np.linalg.norm(v, axis=-1))
    K = _skew(v)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) as (w, x, y, z) with w ≥ 0, by Shepperd's method.

    The largest of 4w², 4x², 4y², 4z² is computed from the diagonal and the
    others from off-diagonal sums, so no component is lost near θ = π.
    """
    R = _matrices(R)
    trace = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    candidates = np.stack([trace, R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]], axis=-1)
    choice = np.argmax(candidates, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):  # unchosen candidates may be 0/0
        w4 = np.sqrt(np.maximum(1.0 + trace, 0.0)) * 2.0
        qw = np.stack([w4 / 4.0, (R[..., 2, 1] - R[..., 1, 2]) / w4,
                       (R[..., 0, 2] - R[..., 2, 0]) / w4, (R[..., 1, 0] - R[..., 0, 1]) / w4],
                      axis=-1)
        x4 = np.sqrt(np.maximum(1.0 + R[..., 0, 0] - R[..., 1, 1] - R[..., 2, 2], 0.0)) * 2.0
        qx = np.stack([(R[..., 2, 1] - R[..., 1, 2]) / x4, x4 / 4.0,
                       (R[..., 0, 1] + R[..., 1, 0]) / x4, (R[..., 0, 2] + R[..., 2, 0]) / x4],
                      axis=-1)
        y4 = np.sqrt(np.maximum(1.0 - R[..., 0, 0] + R[..., 1, 1] - R[..., 2, 2], 0.0)) * 2.0
        qy = np.stack([(R[..., 0, 2] - R[..., 2, 0]) / y4, (R[..., 0, 1] + R[..., 1, 0]) / y4,
                       y4 / 4.0, (R[..., 1, 2] + R[..., 2, 1]) / y4], axis=-1)
        z4 = np.sqrt(np.maximum(1.0 - R[..., 0, 0] - R[..., 1, 1] + R[..., 2, 2], 0.0)) * 2.0
        qz = np.stack([(R[..., 1, 0] - R[..., 0, 1]) / z4, (R[..., 0, 2] + R[..., 2, 0]) / z4,
                       (R[..., 1, 2] + R[..., 2, 1]) / z4, z4 / 4.0], axis=-1)
    q = np.choose(choice[..., None], [qw, qx, qy, qz])
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0.0, -q, q)


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of quaternions (..., 4) (w, x, y, z), normalised first."""
    q = _vectors(q, 4, "quaternions")
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        raise InputError("a quaternion of zero length has no rotation")
    w, x, y, z = np.moveaxis(q / norm, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def quaternion_to_expmap(q: np.ndarray) -> np.ndarray:
    """Exponential-map vectors (..., 3) with |v| ≤ π of quaternions (..., 4) (w, x, y, z)."""
    q = _vectors(q, 4, "quaternions")
    q = np.where(q[..., :1] < 0.0, -q, q)
    w, xyz = q[..., 0], q[..., 1:]
    n = np.linalg.norm(xyz, axis=-1)
    small = n < _SMALL_ANGLE * np.maximum(w, 1e-300)
    safe_n = np.where(small, 1.0, n)
    ratio = n / np.where(w > 0, w, 1.0)
    scale = np.where(small, (2.0 / np.where(w > 0, w, 1.0)) * (1.0 - ratio * ratio / 3.0),
                     2.0 * np.arctan2(n, w) / safe_n)
    return xyz * scale[..., None]


def matrix_to_expmap(R: np.ndarray) -> np.ndarray:
    """Exponential-map vectors (..., 3), |v| ∈ [0, π], of rotation matrices.

    Through Shepperd's quaternion, so the axis survives at θ = π (where the
    sign of v is arbitrary: both ±v are the same rotation).
    """
    return quaternion_to_expmap(matrix_to_quaternion(R))


def axis_angle_to_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) by ``angle`` (...) about ``axis`` (..., 3), normalised."""
    axis = _vectors(axis, 3, "rotation axes")
    norm = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(norm == 0.0):
        raise InputError("a rotation axis of zero length has no direction")
    angle = np.asarray(angle, dtype=np.float64)
    return expmap_to_matrix(axis / norm * angle[..., None])


def matrix_to_axis_angle(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit axes (..., 3) and angles (...) in [0, π]; the axis of the identity is (1, 0, 0)."""
    v = matrix_to_expmap(R)
    angle = np.linalg.norm(v, axis=-1)
    axis = np.where(angle[..., None] > 0.0, v / np.where(angle > 0.0, angle, 1.0)[..., None],
                    np.array([1.0, 0.0, 0.0]))
    return axis, angle


def reparameterise_expmap(v: np.ndarray) -> np.ndarray:
    """The same rotations with |v| ≤ π (Grassia 1998): v ← (1 - 2πk/|v|) v for |v| > π.

    k = ⌈(|v| - π) / 2π⌉, which is 1 for π < |v| ≤ 3π, the case after one update.
    """
    v = _vectors(v, 3, "exponential-map vectors")
    theta = np.linalg.norm(v, axis=-1)
    turns = np.ceil((theta - np.pi) / (2.0 * np.pi))
    far = turns > 0
    if not np.any(far):
        return v.copy()
    factor = np.where(far, 1.0 - 2.0 * np.pi * turns / np.where(far, theta, 1.0), 1.0)
    return v * factor[..., None]


def is_rotation_matrix(R: np.ndarray, atol: float = 1e-6) -> np.ndarray:
    """Whether each matrix (..., 3, 3) is orthonormal with determinant +1 (within atol)."""
    R = _matrices(R)
    orthonormal = np.all(np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)) <= atol, axis=(-2, -1))
    return orthonormal & (np.abs(np.linalg.det(R) - 1.0) <= atol)
