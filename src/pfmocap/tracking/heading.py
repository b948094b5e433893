"""Front and back: the pose a body's silhouettes cannot tell from its own.

Seen all round, a body turned half a turn with its limbs where the other side's were
casts nearly the silhouettes it did: the torso is nearly as deep as it is wide, so the
pose reflected through the body's coronal plane (the vertical plane through the pelvis
along the shoulders and hips), left and right renamed, is the one silhouettes confuse
with the truth. :func:`front_to_back` builds it — the root turned by half a turn
(:func:`turned_round`), then every joint fitted to the reflected joints
(:class:`pfmocap.body.retarget.JointPositionFit`) — so that the initialiser and the
tracker can score both and keep the better: 2D keypoints tell them apart, and so do
edges inside the silhouette, where silhouettes alone do not.
"""

from __future__ import annotations

import numpy as np

from pfmocap.body.retarget import JointPositionFit
from pfmocap.geometry.rotations import elementary_rotation, expmap_to_matrix, matrix_to_expmap

FIT_ITERATIONS = 30  # Levenberg–Marquardt iterations of the reflected pose's fit


def heading_dof(skeleton) -> int:
    """The root rotation DOF that turns the body about the vertical at rest: the one whose
    change leaves the pelvis-to-top-joint direction most nearly upright."""
    rest = skeleton.rest_state(1)
    top = int(np.argmax(skeleton.joint_positions(rest)[0, :, 2]))
    tilt = []
    for k in range(3, 6):
        turned = rest.copy()
        turned[0, k] = 0.7
        joints = skeleton.joint_positions(turned)[0]
        up = joints[top] - joints[0]
        tilt.append(1.0 - up[2] / np.linalg.norm(up))
    return 3 + int(np.argmin(tilt))


def turned_round(skeleton, state: np.ndarray, heading: int) -> np.ndarray:
    """The state turned by half a turn about the vertical (front for back)."""
    flipped = state.copy()
    if skeleton.joints[0].uses_euler():
        flipped[heading] = (state[heading] + 2 * np.pi) % (2 * np.pi) - np.pi
    else:
        flipped[3:6] = matrix_to_expmap(elementary_rotation(2, np.pi)
                                        @ expmap_to_matrix(state[3:6]))
    return flipped


def facing_alike(skeleton, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two states face within 90° of each other (their hips' left-right axes,
    seen from above)."""
    names = skeleton.joint_names
    left, right = names.index("l_hip"), names.index("r_hip")
    joints = skeleton.joint_positions(np.stack([a, b]))
    across = joints[:, left, :2] - joints[:, right, :2]
    return float(across[0] @ across[1]) > 0.0


def mirror_names(names: list[str]) -> np.ndarray:
    """For each joint, the index of its other side's (``l_`` ↔ ``r_``; itself if none)."""
    index = {name: k for k, name in enumerate(names)}
    other = {"l_": "r_", "r_": "l_"}
    return np.array([index.get(other.get(name[:2], "") + name[2:], k)
                     for k, name in enumerate(names)])


def coronal_reflection(joints: np.ndarray, names: list[str]) -> np.ndarray:
    """Joints (J, 3) reflected through the body's coronal plane — vertical, through the
    pelvis (joint 0), along the line from the right hip and shoulder to the left ones —
    and renamed left for right: where the body turned round would put each joint."""
    lateral = np.zeros(3)
    for side in ("hip", "shoulder"):
        if f"l_{side}" in names and f"r_{side}" in names:
            lateral += joints[names.index(f"l_{side}")] - joints[names.index(f"r_{side}")]
    lateral[2] = 0.0
    if np.linalg.norm(lateral) < 1e-9:  # no sides to tell: the body's own forward unknown
        return joints.copy()
    facing = np.cross(lateral, (0.0, 0.0, 1.0))
    facing /= np.linalg.norm(facing)
    reflected = joints - 2.0 * ((joints - joints[0]) @ facing)[:, None] * facing
    return reflected[mirror_names(names)]


def front_to_back(skeleton, state: np.ndarray, heading: int | None = None) -> np.ndarray:
    """The state (D,) the silhouettes confuse with ``state``: its joints reflected through
    the coronal plane and renamed (:func:`coronal_reflection`), fitted from the state
    turned round, within the joint limits."""
    heading = heading_dof(skeleton) if heading is None else heading
    target = coronal_reflection(skeleton.joint_positions(state[None])[0],
                                skeleton.joint_names)
    start = turned_round(skeleton, np.asarray(state, dtype=float), heading)
    fitted, _ = JointPositionFit(skeleton).solve(start, target, FIT_ITERATIONS)
    return fitted
