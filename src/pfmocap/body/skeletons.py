"""The skeletons pfmocap ships: the standard tracking skeleton and PARSEC bodytrack's.

World at rest: z up, the subject faces -y, their left is +x (so BVH files,
whose subjects face +z with y up, land facing -y). The rest pose is a T-pose.
DOFs of balls and saddles are named by the rest axis they turn about
(``l_hip.x``); hinges by the motion (``l_knee.flex``, positive = flexion).
"""

from __future__ import annotations

import numpy as np

from pfmocap.body.skeleton import Joint, Skeleton
from pfmocap.errors import InputError

# Limits are the normal active ranges of the American Academy of Orthopaedic
# Surgeons ("Joint motion: method of measuring and recording", AAOS 1965), in
# degrees, widened by a MARGIN because healthy subjects in motion capture
# exceed the averages. Where no AAOS range exists (clavicle, toes, the split of
# the spine and neck between two joints), the ranges are generous estimates.
MARGIN = 10.0


def _limits(*ranges: tuple[float, float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    lower = tuple(float(np.deg2rad(lo - MARGIN)) for lo, _ in ranges)
    upper = tuple(float(np.deg2rad(hi + MARGIN)) for _, hi in ranges)
    return lower, upper


def _ball(name: str, parent: int, offset: tuple[float, float, float],
          *ranges: tuple[float, float], parameterisation: str = "euler",
          order: str = "XYZ") -> Joint:
    lower, upper = _limits(*ranges)
    return Joint(name, parent, offset, "ball", ("x", "y", "z"), lower, upper,
                 parameterisation=parameterisation, order=order)


def _saddle(name: str, parent: int, offset: tuple[float, float, float], order: str,
            *ranges: tuple[float, float]) -> Joint:
    lower, upper = _limits(*ranges)
    return Joint(name, parent, offset, "saddle", tuple(order.lower()), lower, upper, order=order)


def _hinge(name: str, parent: int, offset: tuple[float, float, float], axis: str,
           motion: str, low: float, high: float) -> Joint:
    lower, upper = _limits((low, high))
    return Joint(name, parent, offset, "hinge", (motion,), lower, upper, axis=axis)


def _fixed(name: str, parent: int, offset: tuple[float, float, float]) -> Joint:
    return Joint(name, parent, offset, "fixed")


def standard(parameterisation: str = "euler") -> Skeleton:
    """pfmocap's tracking skeleton: 21 joints, 43 DOF, a 1.75 m adult in a T-pose.

    It covers the 15 joints of the HumanEva error metric (pelvis, thorax, head,
    shoulders, elbows, wrists, hips, knees, ankles). Segment lengths follow the
    proportions of Winter (2009, "Biomechanics and motor control of human
    movement", table 4.1). ``parameterisation`` ("euler" or "expmap") is that of
    the spine, neck, hip and shoulder balls; for the exponential map the Euler
    ranges become a box on the rotation vector's components (a first-order
    approximation, exact about a single axis).
    """
    p = parameterisation
    root_lower = (-np.inf,) * 3 + (-np.pi,) * 3
    root_upper = (np.inf,) * 3 + (np.pi,) * 3
    joints = [
        Joint("pelvis", -1, (0.0, 0.0, 0.98), "free", ("tx", "ty", "tz", "rx", "ry", "rz"),
              root_lower, root_upper),
        # thoracolumbar: flexion 80, extension 25, lateral bending 35, rotation 45 (AAOS),
        # shared by the lower spine and the thorax
        _ball("spine", 0, (0.0, 0.0, 0.10), (-15, 40), (-18, 18), (-23, 23), parameterisation=p),
        _ball("thorax", 1, (0.0, 0.0, 0.22), (-15, 40), (-18, 18), (-23, 23), parameterisation=p),
        # cervical: flexion 45, extension 45, lateral bending 45, rotation 60 (AAOS)
        _ball("neck", 2, (0.0, 0.0, 0.16), (-25, 25), (-25, 25), (-30, 30), parameterisation=p),
        _saddle("head", 3, (0.0, 0.0, 0.12), "XZ", (-25, 25), (-30, 30)),
        # clavicles: elevation about 30, protraction and retraction about 25 (estimates)
        _saddle("l_clavicle", 2, (0.03, -0.02, 0.12), "ZY", (-25, 25), (-30, 10)),
        # shoulder from the T-pose: horizontal flexion 135 / extension 45 about z,
        # adduction down to the side and beyond / abduction overhead about y,
        # rotation 70 internal / 90 external about the arm (AAOS, re-based on the T-pose)
        _ball("l_shoulder", 5, (0.15, 0.02, 0.01), (-90, 90), (-90, 120), (-135, 45),
              parameterisation=p),
        _hinge("l_elbow", 6, (0.29, 0.0, 0.0), "-z", "flex", 0.0, 150.0),  # AAOS 0–150
        _fixed("l_wrist", 7, (0.25, 0.0, 0.0)),
        _saddle("r_clavicle", 2, (-0.03, -0.02, 0.12), "ZY", (-25, 25), (-10, 30)),
        _ball("r_shoulder", 9, (-0.15, 0.02, 0.01), (-90, 90), (-120, 90), (-45, 135),
              parameterisation=p),
        _hinge("r_elbow", 10, (-0.29, 0.0, 0.0), "z", "flex", 0.0, 150.0),
        _fixed("r_wrist", 11, (-0.25, 0.0, 0.0)),
        # hip: flexion 120 (negative x here), extension 30, abduction 45, adduction 30,
        # internal and external rotation 45 (AAOS)
        _ball("l_hip", 0, (0.09, 0.0, -0.05), (-120, 30), (-45, 30), (-45, 45),
              parameterisation=p),
        _hinge("l_knee", 13, (0.0, 0.0, -0.43), "x", "flex", 0.0, 135.0),  # AAOS 0–135
        # ankle: dorsiflexion 20 (negative x), plantarflexion 50 (AAOS); inversion 35,
        # eversion 15 about the foot's axis (AAOS subtalar), taken symmetric
        _saddle("l_ankle", 14, (0.0, 0.0, -0.43), "XY", (-20, 50), (-35, 35)),
        # toes: metatarsophalangeal extension 70, flexion 45 (estimates after AAOS)
        _hinge("l_toe", 15, (0.0, -0.14, -0.05), "x", "flex", -70.0, 45.0),
        _ball("r_hip", 0, (-0.09, 0.0, -0.05), (-120, 30), (-30, 45), (-45, 45),
              parameterisation=p),
        _hinge("r_knee", 17, (0.0, 0.0, -0.43), "x", "flex", 0.0, 135.0),
        _saddle("r_ankle", 18, (0.0, 0.0, -0.43), "XY", (-20, 50), (-35, 35)),
        _hinge("r_toe", 19, (0.0, -0.14, -0.05), "x", "flex", -70.0, 45.0),
    ]
    return Skeleton(joints)


#: The 15 joints of the HumanEva error metric, by their names in :func:`standard`.
HUMANEVA_JOINTS = ("pelvis", "thorax", "head", "l_shoulder", "l_elbow", "l_wrist",
                   "r_shoulder", "r_elbow", "r_wrist", "l_hip", "l_knee", "l_ankle",
                   "r_hip", "r_knee", "r_ankle")


#: The standard skeleton's joints in the groups that the tracker, the initialiser, the
#: exploration, the collision check and the checks without truth work on: the torso
#: with the head, and each limb from its root (clavicle, hip) down.
TORSO = ("pelvis", "spine", "thorax", "neck", "head")
LEFT_ARM = ("l_clavicle", "l_shoulder", "l_elbow", "l_wrist")
RIGHT_ARM = ("r_clavicle", "r_shoulder", "r_elbow", "r_wrist")
LEFT_LEG = ("l_hip", "l_knee", "l_ankle", "l_toe")
RIGHT_LEG = ("r_hip", "r_knee", "r_ankle", "r_toe")
LIMBS = (LEFT_ARM, RIGHT_ARM, LEFT_LEG, RIGHT_LEG)
#: the limbs' middle and end joints (elbows, wrists, knees, ankles)
LIMB_JOINTS = ("l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_knee", "r_knee", "l_ankle",
               "r_ankle")


# bodytrack's constant frame changes (BodyGeometry.h of PARSEC bodytrack), row-major
_X180 = (1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
_Y180 = (-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0)
_X_MINUS_90 = (1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0)
_X_PLUS_90 = (1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
_SHOULDER = (0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0)
# bodytrack builds E(a, b, c) = Rz(c) Rx(a) Ry(b) and uses its inverse at every joint but
# the root: Ry(-b) Rx(-a) Rz(-c)
_INVERSE_ZXY = (("y", 1, -1.0), ("x", 0, -1.0), ("z", 2, -1.0))

#: For each of our state's DOFs, its index among bodytrack's 31 values (parents first here).
BODYTRACK_ORDER = np.array([3, 4, 5, 0, 1, 2, 6, 7, 8, 9, 10, 11, 12, 13, 26, 27, 14, 15,
                            16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 28, 29, 30])


def bodytrack(lengths_mm: np.ndarray, lower: np.ndarray | None = None,
              upper: np.ndarray | None = None) -> Skeleton:
    """The 31-DOF skeleton of PARSEC bodytrack, posed exactly as its reference code.

    ``lengths_mm`` are the 18 lengths of ``BodyShapeParameters.txt``; ``lower``
    and ``upper`` the limits of ``PoseParameters.txt`` in the file's order
    (radians, millimetres), default ±π and ±100 m — bodytrack's own code never
    enforces them (``BodyPose::Valid`` returns true) and its ``InitialPose.txt``
    lies outside 14 of them. World z up, millimetres in the files, metres
    here; joint names follow bodytrack's left/right. Convert file poses with
    :func:`from_bodytrack_pose`. The tree (BodyGeometry::ComputeGeometry):
    pelvis → hips → knees → ankles; pelvis → thorax (pivoting at the pelvis)
    → neck → clavicles (pivoting at the neck) → shoulders → elbows → wrists;
    neck → head → head top.
    """
    L = np.asarray(lengths_mm, dtype=np.float64) / 1000.0
    if L.shape != (18,):
        raise InputError(f"bodytrack needs its 18 lengths, got shape {L.shape}")
    low = np.full(31, -np.pi) if lower is None else np.asarray(lower, dtype=np.float64)
    high = np.full(31, np.pi) if upper is None else np.asarray(upper, dtype=np.float64)
    if lower is None:
        low[3:6] = -1e5
    if upper is None:
        high[3:6] = 1e5
    scale = np.ones(31)
    scale[3:6] = 1e-3
    ours_low, ours_high = low[BODYTRACK_ORDER] * scale[BODYTRACK_ORDER], \
        high[BODYTRACK_ORDER] * scale[BODYTRACK_ORDER]
    cursor = iter(range(31))

    def limits(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        k = [next(cursor) for _ in range(n)]
        return tuple(float(ours_low[i]) for i in k), tuple(float(ours_high[i]) for i in k)

    def ball(name: str, parent: int, offset: tuple[float, float, float],
             rest: tuple[float, ...]) -> Joint:
        lo, hi = limits(3)
        return Joint(name, parent, offset, "ball", ("x", "y", "z"), lo, hi,
                     factors=_INVERSE_ZXY, rest_rotation=rest)

    def saddle(name: str, parent: int, rest: tuple[float, ...],
               factors: tuple[tuple[str, int, float], ...], names: tuple[str, str]) -> Joint:
        lo, hi = limits(2)
        return Joint(name, parent, (0.0, 0.0, 0.0), "saddle", names, lo, hi, factors=factors,
                     rest_rotation=rest)

    def hinge(name: str, parent: int, offset: tuple[float, float, float]) -> Joint:
        lo, hi = limits(1)
        return Joint(name, parent, offset, "hinge", ("flex",), lo, hi, axis="-y")

    root_lo, root_hi = limits(6)
    joints = [
        Joint("pelvis", -1, (0.0, 0.0, 0.0), "free", ("tx", "ty", "tz", "rx", "ry", "rz"),
              root_lo, root_hi, factors=(("z", 5, 1.0), ("x", 3, 1.0), ("y", 4, 1.0))),
        ball("l_hip", 0, (0.0, L[1], 0.0), _Y180),
        hinge("l_knee", 1, (0.0, 0.0, L[2])),
        Joint("l_ankle", 2, (0.0, 0.0, L[3]), "fixed"),
        ball("r_hip", 0, (0.0, -L[5], 0.0), _Y180),
        hinge("r_knee", 4, (0.0, 0.0, L[6])),
        Joint("r_ankle", 5, (0.0, 0.0, L[7]), "fixed"),
        saddle("thorax", 0, _X180, (("y", 0, -1.0), ("z", 1, -1.0)), ("y", "z")),
        Joint("neck", 7, (0.0, 0.0, -L[0]), "fixed"),
        saddle("l_clavicle", 8, _X_MINUS_90, (("y", 1, -1.0), ("x", 0, -1.0)), ("x", "y")),
        ball("l_shoulder", 9, (0.0, 0.0, -L[9]), _SHOULDER),
        hinge("l_elbow", 10, (0.0, 0.0, -L[10])),
        Joint("l_wrist", 11, (0.0, 0.0, -L[11]), "fixed"),
        saddle("r_clavicle", 8, _X_PLUS_90, (("y", 1, -1.0), ("x", 0, -1.0)), ("x", "y")),
        ball("r_shoulder", 13, (0.0, 0.0, -L[13]), _SHOULDER),
        hinge("r_elbow", 14, (0.0, 0.0, -L[14])),
        Joint("r_wrist", 15, (0.0, 0.0, -L[15]), "fixed"),
        ball("head", 8, (0.0, 0.0, 0.0), _X180),
        Joint("head_top", 17, (0.0, 0.0, L[17]), "fixed"),
    ]
    return Skeleton(joints)


def from_bodytrack_pose(values: np.ndarray) -> np.ndarray:
    """States (…, 31) of :func:`bodytrack` from poses in the file's order and units."""
    values = np.asarray(values, dtype=np.float64)
    if values.shape[-1] != 31:
        raise InputError(f"a bodytrack pose has 31 values, got shape {values.shape}")
    state = values[..., BODYTRACK_ORDER].copy()
    state[..., :3] /= 1000.0
    return state


def to_bodytrack_pose(states: np.ndarray) -> np.ndarray:
    """Poses in bodytrack's order and units (mm) from states (…, 31) of :func:`bodytrack`."""
    states = np.asarray(states, dtype=np.float64)
    values = np.empty_like(states)
    values[..., BODYTRACK_ORDER] = states
    values[..., 3:6] *= 1000.0
    return values


def neutral_state(skeleton) -> np.ndarray:
    """The rest state with the arms hanging: each shoulder turned (on a coarse grid of its
    DOFs, within the limits) so that its wrist is lowest."""
    layout = skeleton.layout
    state = skeleton.rest_state()
    names = skeleton.joint_names
    for side in ("l", "r"):
        if f"{side}_shoulder" not in names or f"{side}_wrist" not in names:
            continue
        block = layout.slices[names.index(f"{side}_shoulder")]
        size = block.stop - block.start
        grid = np.stack(np.meshgrid(*[np.linspace(-1.6, 1.6, 9)] * size, indexing="ij"),
                        axis=-1).reshape(-1, size)
        candidates = np.repeat(state[None], len(grid), axis=0)
        candidates[:, block] = grid
        candidates = layout.clip(candidates)
        wrist = skeleton.joint_positions(candidates)[:, names.index(f"{side}_wrist"), 2]
        state = candidates[int(np.argmin(wrist))]
    return state
