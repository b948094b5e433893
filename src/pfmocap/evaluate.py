"""How good a tracked motion is, against the truth.

* MPJPE: mean per-joint position error (mm) over the 15 HumanEva joints
  (:data:`pfmocap.body.skeletons.HUMANEVA_JOINTS`), per frame and per joint;
  PA-MPJPE after aligning each frame by the similarity (rotation, translation,
  scale) that best fits the truth (Procrustes, Umeyama's solution); the share of
  frames whose MPJPE is over 100 mm.
* Joint-angle errors (degrees): the angle of R_estimated⁻¹ R_true of each
  joint's rotation relative to its parent.
* Bone-length consistency: each bone's standard deviation over the frames (mm).
* Jitter: mean magnitude of the joints' acceleration (m/s²), by second
  differences.
* Shape: the error of the height (mm), and the mean distance between the two
  rest surfaces (mm; both ways, nearest points).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from pfmocap.body.skeletons import HUMANEVA_JOINTS
from pfmocap.errors import InputError


def _check_positions(estimate: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    estimate, truth = np.asarray(estimate, dtype=float), np.asarray(truth, dtype=float)
    if estimate.shape != truth.shape or estimate.ndim != 3 or estimate.shape[-1] != 3:
        raise InputError(f"joint positions must both be (T, J, 3), got {estimate.shape} and "
                         f"{truth.shape}")
    return estimate, truth


def joint_errors_mm(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Distance (T, J) in mm between estimated and true joints (metres in)."""
    estimate, truth = _check_positions(estimate, truth)
    return np.linalg.norm(estimate - truth, axis=-1) * 1000.0


def procrustes_align(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Each frame of ``estimate`` (T, J, 3) moved by the similarity s R x + t that best fits
    the same frame of ``truth`` in least squares (Umeyama 1991)."""
    estimate, truth = _check_positions(estimate, truth)
    out = np.empty_like(estimate)
    for t, (x, y) in enumerate(zip(estimate, truth, strict=True)):
        mx, my = x.mean(axis=0), y.mean(axis=0)
        xc, yc = x - mx, y - my
        u, singular, vt = np.linalg.svd(yc.T @ xc)
        d = np.sign(np.linalg.det(u @ vt))
        correction = np.diag([1.0, 1.0, d])
        rotation = u @ correction @ vt
        variance = (xc * xc).sum()
        scale = (singular * np.diag(correction)).sum() / variance if variance > 0 else 1.0
        out[t] = scale * xc @ rotation.T + my
    return out


def select_joints(positions: np.ndarray, joint_names: list[str],
                  joints: tuple[str, ...] = HUMANEVA_JOINTS) -> np.ndarray:
    """The columns of ``joints`` from positions (T, J, 3) named ``joint_names``."""
    missing = [j for j in joints if j not in joint_names]
    if missing:
        raise InputError(f"the motion has no joints {missing}")
    return np.asarray(positions)[:, [list(joint_names).index(j) for j in joints]]


def joint_angle_errors_deg(skeleton, estimate_states: np.ndarray,
                           true_states: np.ndarray) -> np.ndarray:
    """Angle (T, J) in degrees between estimated and true local joint rotations."""
    a = skeleton.local_rotations(np.atleast_2d(estimate_states))
    b = skeleton.local_rotations(np.atleast_2d(true_states))
    relative = np.einsum("tjba,tjbc->tjac", a, b)  # Aᵀ B
    cosine = np.clip((np.trace(relative, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    return np.degrees(np.arccos(cosine))


def bone_length_spread_mm(positions: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """Standard deviation over frames of each bone's length (J − 1,), mm."""
    positions = np.asarray(positions, dtype=float)
    children = np.flatnonzero(np.asarray(parents) >= 0)
    lengths = np.linalg.norm(positions[:, children] - positions[:, parents[children]], axis=-1)
    return lengths.std(axis=0) * 1000.0


def jitter(positions: np.ndarray, fps: float) -> float:
    """Mean magnitude of the joints' acceleration (m/s²) by second differences."""
    positions = np.asarray(positions, dtype=float)
    if len(positions) < 3:
        return 0.0
    acceleration = (positions[2:] - 2 * positions[1:-1] + positions[:-2]) * fps**2
    return float(np.linalg.norm(acceleration, axis=-1).mean())


def surface_distance_mm(a: np.ndarray, b: np.ndarray) -> float:
    """Mean distance (mm) from each point of one surface to the nearest of the other, both
    ways (vertices (V, 3) and (V', 3), metres)."""
    ab = cKDTree(b).query(a)[0]
    ba = cKDTree(a).query(b)[0]
    return float(0.5 * (ab.mean() + ba.mean()) * 1000.0)


def motion_errors(estimate: np.ndarray, truth: np.ndarray, joint_names: list[str],
                  joints: tuple[str, ...] = HUMANEVA_JOINTS) -> dict:
    """MPJPE, PA-MPJPE (mm), per-joint and per-frame errors and the share of frames over
    100 mm, over ``joints``."""
    estimate, truth = _check_positions(estimate, truth)
    if estimate.shape[1] != len(joint_names):
        raise InputError(f"{len(joint_names)} joint names for {estimate.shape[1]} joints")
    e = select_joints(estimate, joint_names, joints)
    t = select_joints(truth, joint_names, joints)
    errors = joint_errors_mm(e, t)
    aligned = joint_errors_mm(procrustes_align(e, t), t)
    per_frame = errors.mean(axis=1)
    return {
        "frames": int(len(errors)),
        "mpjpe_mm": float(errors.mean()),
        "pa_mpjpe_mm": float(aligned.mean()),
        "per_joint_mm": {name: float(v) for name, v in zip(joints, errors.mean(axis=0),
                                                             strict=True)},
        "per_frame_mm": per_frame.tolist(),
        "frames_over_100mm": int((per_frame > 100.0).sum()),
        "rate_over_100mm": float((per_frame > 100.0).mean()),
    }
