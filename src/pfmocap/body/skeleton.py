"""The articulated skeleton: kinematic tree, the layout of its state vector, forward kinematics.

A state x (D,) is the root translation (3, metres) and root rotation (3,
exponential map), then each joint's degrees of freedom in joint order: a
hinge (1 angle about a fixed axis), a saddle (2 Euler angles), a ball (3:
exponential map or Euler angles, chosen per joint) or nothing (a fixed joint).
Rotations are of the joint's frame relative to its parent's, about axes of the
parent's frame at rest, so that state 0 is the rest pose and every rest frame
is aligned with the world's.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from pfmocap.body._kinematics_kernel import (
    BALL_EXPMAP,
    EULER,
    FIXED,
    FREE,
    FREE_EULER,
    HINGE,
    forward_kinematics_kernel,
)
from pfmocap.errors import InputError
from pfmocap.geometry.rotations import elementary_rotation

_AXES = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}
KINDS = ("free", "ball", "saddle", "hinge", "fixed")


@dataclass(frozen=True)
class Joint:
    """How a joint moves: ``kind`` is free (the root), ball, saddle, hinge or fixed.

    ``parameterisation`` of a ball is "expmap" or "euler" (the root's rotation
    is an exponential map unless it has an ``order`` or ``factors``); ``order``
    names the Euler axes of a ball (3 letters) or saddle (2), intrinsic, upper
    case; ``factors`` may instead spell the Euler product out as (axis, DOF
    index, sign) triples, R = Π R_axis(sign · q[index]), for layouts such as
    bodytrack's inverted ZXY angles. ``axis`` is a hinge's axis ("x", "-z", or
    a 3-vector). ``rest_rotation`` (9 numbers, row-major) is a constant rotation
    between the parent's frame and the joint's, applied before the DOF rotation.
    ``names`` give each DOF's suffix ("flex", …) and ``lower`` / ``upper`` its
    limits.
    """

    name: str
    parent: int
    offset: tuple[float, float, float]
    kind: str
    names: tuple[str, ...] = ()
    lower: tuple[float, ...] = ()
    upper: tuple[float, ...] = ()
    parameterisation: str = "euler"
    order: str = ""
    axis: str | tuple[float, float, float] = "x"
    factors: tuple[tuple[str, int, float], ...] = ()
    rest_rotation: tuple[float, ...] | None = None

    def euler_factors(self) -> tuple[tuple[int, int, float], ...]:
        """(axis index, DOF index within the joint, sign) of each elementary rotation."""
        if self.factors:
            return tuple(("xyz".index(a.lower()), int(k), float(s)) for a, k, s in self.factors)
        first = 3 if self.kind == "free" else 0
        return tuple(("xyz".index(a), first + k, 1.0) for k, a in enumerate(self.order.lower()))

    def uses_euler(self) -> bool:
        """Whether the joint's rotation is a product of elementary rotations."""
        if self.kind == "free":  # the root turns by an exponential map unless axes are given
            return bool(self.order or self.factors)
        return self.kind == "saddle" or (self.kind == "ball" and self.parameterisation == "euler")

    @property
    def size(self) -> int:
        """Number of degrees of freedom."""
        return {"free": 6, "ball": 3, "saddle": 2, "hinge": 1, "fixed": 0}[self.kind]


@dataclass(frozen=True)
class Dof:
    """One degree of freedom of the state vector."""

    name: str
    joint: int
    lower: float
    upper: float


@dataclass
class DofLayout:
    """Names, owners and limits of every entry of the state vector."""

    dofs: list[Dof]
    slices: list[slice]

    @property
    def size(self) -> int:
        """State dimension D."""
        return len(self.dofs)

    @property
    def names(self) -> list[str]:
        """DOF names like "l_knee.flex", in state order."""
        return [d.name for d in self.dofs]

    @property
    def lower(self) -> np.ndarray:
        """Lower limits (D,)."""
        return np.array([d.lower for d in self.dofs])

    @property
    def upper(self) -> np.ndarray:
        """Upper limits (D,)."""
        return np.array([d.upper for d in self.dofs])

    def index(self, name: str) -> int:
        """Position of the DOF called ``name`` in the state vector."""
        for k, dof in enumerate(self.dofs):
            if dof.name == name:
                return k
        raise InputError(f"no degree of freedom called {name!r}; there are {', '.join(self.names)}")

    def clip(self, states: np.ndarray) -> np.ndarray:
        """States with every DOF clipped to its limits."""
        return np.clip(states, self.lower, self.upper)


def _axis_vector(axis: str | tuple[float, float, float]) -> np.ndarray:
    if isinstance(axis, str):
        sign = -1.0 if axis.startswith("-") else 1.0
        try:
            return sign * _AXES[axis.lstrip("+-")]
        except KeyError:
            raise InputError(f"hinge axis must be x, y, z (optionally signed), got {axis!r}") \
                from None
    vector = np.asarray(axis, dtype=np.float64)
    return vector / np.linalg.norm(vector)


def _hinge_matrices(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) by ``angle`` (N,) about the unit ``axis``."""
    c, s = np.cos(angle)[:, None, None], np.sin(angle)[:, None, None]
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def _expmap_matrices(v: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) of rotation vectors (N, 3): cos θ I + sinc θ K + (1-cos θ)/θ² v vᵀ."""
    theta2 = np.einsum("ij,ij->i", v, v)
    theta = np.sqrt(theta2)
    small = theta < 1e-4
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    c = np.where(small, 1.0 - theta2 / 2.0, np.cos(safe))
    R = b[:, None, None] * (v[:, :, None] * v[:, None, :])
    R[:, 0, 0] += c
    R[:, 1, 1] += c
    R[:, 2, 2] += c
    av = a[:, None] * v
    R[:, 0, 1] -= av[:, 2]
    R[:, 0, 2] += av[:, 1]
    R[:, 1, 0] += av[:, 2]
    R[:, 1, 2] -= av[:, 0]
    R[:, 2, 0] -= av[:, 1]
    R[:, 2, 1] += av[:, 0]
    return R


@dataclass
class Skeleton:
    """A kinematic tree of joints (parents first) with the layout of its state.

    ``offsets[j]`` is joint j's rest position relative to its parent (metres,
    world axes; the root's is its rest position in the world).
    """

    joints: list[Joint]
    layout: DofLayout = field(init=False)

    def __post_init__(self) -> None:
        dofs: list[Dof] = []
        slices: list[slice] = []
        for j, joint in enumerate(self.joints):
            if joint.kind not in KINDS:
                raise InputError(f"joint {joint.name}: kind must be one of {KINDS}")
            if joint.parent >= j or (joint.parent < 0) != (j == 0):
                raise InputError(f"joint {joint.name}: parents must come first and only joint 0 "
                                 "is the root")
            if (joint.kind == "free") != (j == 0):
                raise InputError(f"joint {joint.name}: the root and only the root is free")
            if not len(joint.names) == len(joint.lower) == len(joint.upper) == joint.size:
                raise InputError(f"joint {joint.name}: give {joint.size} DOF names and limits")
            rotation_dofs = 3 if joint.kind == "free" else joint.size
            if joint.uses_euler() and not joint.factors and len(joint.order) != rotation_dofs:
                raise InputError(f"joint {joint.name}: an Euler order of {rotation_dofs} axes "
                                 "needed")
            if joint.kind == "ball" and joint.parameterisation not in ("euler", "expmap"):
                raise InputError(f"joint {joint.name}: a rotation is 'euler' or 'expmap'")
            self._check_rotation(joint)
            start = len(dofs)
            dofs += [Dof(f"{joint.name}.{suffix}", j, lo, hi)
                     for suffix, lo, hi in zip(joint.names, joint.lower, joint.upper, strict=True)]
            slices.append(slice(start, len(dofs)))
        self.layout = DofLayout(dofs, slices)
        self._hinge_axes = {j: _axis_vector(joint.axis) for j, joint in enumerate(self.joints)
                            if joint.kind == "hinge"}

    @staticmethod
    def _check_rotation(joint: Joint) -> None:
        """Raise unless the joint's Euler axes, factor indices and hinge axis make sense."""
        letters = [a for a, _, _ in joint.factors] if joint.factors else list(joint.order)
        if any(letter.lower() not in "xyz" or len(letter) != 1 for letter in letters):
            raise InputError(f"joint {joint.name}: Euler axes are x, y or z, got {letters}")
        if any(a.lower() == b.lower() for a, b in zip(letters, letters[1:], strict=False)):
            raise InputError(f"joint {joint.name}: the same Euler axis twice in a row, {letters}")
        first = 3 if joint.kind == "free" else 0
        for _, index, _ in joint.factors:
            if not first <= int(index) < joint.size:
                raise InputError(f"joint {joint.name}: Euler factor index {index} is outside "
                                 f"its rotation DOFs {first}…{joint.size - 1}")
        if joint.kind == "hinge" and not isinstance(joint.axis, str) and \
                not np.linalg.norm(joint.axis) > 0:
            raise InputError(f"joint {joint.name}: a hinge axis of zero length")

    @property
    def joint_names(self) -> list[str]:
        """Joint names, parents first."""
        return [joint.name for joint in self.joints]

    @property
    def parents(self) -> np.ndarray:
        """Parent index of each joint (-1 for the root)."""
        return np.array([joint.parent for joint in self.joints])

    @property
    def offsets(self) -> np.ndarray:
        """Rest offsets (J, 3) from each parent, metres."""
        return np.array([joint.offset for joint in self.joints], dtype=np.float64)

    @property
    def n_joints(self) -> int:
        """Number of joints J."""
        return len(self.joints)

    def joint_index(self, name: str) -> int:
        """Index of the joint called ``name``."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise InputError(f"the skeleton has no joint {name!r}") from None

    def dof_indices(self, joint_names) -> np.ndarray:
        """Positions in the state vector (ascending) of the DOFs of the named joints that
        this skeleton has."""
        layout = self.layout
        chosen = [np.arange(layout.slices[j].start, layout.slices[j].stop)
                  for j in range(self.n_joints) if self.joint_names[j] in joint_names]
        return np.concatenate(chosen) if chosen else np.zeros(0, dtype=int)

    def rest_state(self, n: int | None = None) -> np.ndarray:
        """The rest pose: zeros (D,), or (n, D)."""
        return np.zeros(self.layout.size if n is None else (n, self.layout.size))

    def with_offsets(self, offsets: np.ndarray) -> Skeleton:
        """The same skeleton with other rest offsets (J, 3), e.g. a subject's bone lengths."""
        offsets = np.asarray(offsets, dtype=np.float64)
        if offsets.shape != (self.n_joints, 3):
            raise InputError(f"offsets must have shape ({self.n_joints}, 3), got {offsets.shape}")
        out = copy.copy(self)  # only the offsets differ: the layout and the checks stand
        out.joints = [replace(joint, offset=tuple(float(v) for v in offset))
                      for joint, offset in zip(self.joints, offsets, strict=True)]
        if "_kernel_tables" in self.__dict__:
            out.__dict__["_kernel_tables"] = self.kernel_tables_with(out.offsets)
        return out

    def local_rotations(self, states: np.ndarray) -> np.ndarray:
        """Each joint's rotation relative to its parent, (N, J, 3, 3)."""
        return np.stack(self._local_rotations(self._states(states)), axis=1)

    def _local_rotations(self, states: np.ndarray) -> list[np.ndarray]:
        """One contiguous (N, 3, 3) array per joint (batched products run fastest so)."""
        n = states.shape[0]
        identity = np.broadcast_to(np.eye(3), (n, 3, 3))
        rotations = []
        for j, joint in enumerate(self.joints):
            q = states[:, self.layout.slices[j]]
            if joint.uses_euler():
                rotation = identity
                for axis, dof, sign in joint.euler_factors():
                    rotation = rotation @ elementary_rotation(axis, sign * q[:, dof])
            elif joint.kind == "free":
                rotation = _expmap_matrices(np.ascontiguousarray(q[:, 3:]))
            elif joint.kind == "hinge":
                rotation = _hinge_matrices(self._hinge_axes[j], q[:, 0])
            elif joint.kind == "ball":
                rotation = _expmap_matrices(np.ascontiguousarray(q))
            else:
                rotation = identity
            if joint.rest_rotation is not None:
                rotation = np.reshape(joint.rest_rotation, (3, 3)) @ rotation
            rotations.append(rotation)
        return rotations

    def forward_kinematics(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World joint transforms (N, J, 4, 4) and positions (N, J, 3) of states (N, D).

        One compiled pass (numba); a single state (D,) gives (J, 4, 4) and (J, 3).
        """
        single = np.ndim(states) == 1
        states = np.ascontiguousarray(self._states(states))
        transforms = np.empty((states.shape[0], self.n_joints, 4, 4))
        forward_kinematics_kernel(states, *self._kernel_tables, transforms)
        positions = transforms[..., :3, 3]
        if single:
            return transforms[0], positions[0]
        return transforms, positions

    def checked_states(self, states: np.ndarray) -> np.ndarray:
        """States as a C-contiguous float64 array (N, D), or a clear error."""
        return np.ascontiguousarray(self._states(states))

    @property
    def kernel_tables(self) -> tuple[np.ndarray, ...]:
        """The compiled forward kinematics' tables (for kernels that run it inline:
        :func:`pfmocap.body._kinematics_kernel.pose_frames`)."""
        return self._kernel_tables

    def kernel_tables_with(self, offsets: np.ndarray) -> tuple[np.ndarray, ...]:
        """:attr:`kernel_tables` with other rest offsets (J, 3): the kinematics of this
        tree with other bone lengths, without building its skeleton."""
        tables = self._kernel_tables
        return (tables[0], np.ascontiguousarray(offsets, dtype=np.float64), *tables[2:])

    @cached_property
    def _kernel_tables(self) -> tuple[np.ndarray, ...]:
        J = self.n_joints
        kinds = np.empty(J, np.int64)
        orders = np.zeros((J, 3), np.int64)
        factor_dofs = np.zeros((J, 3), np.int64)
        factor_signs = np.zeros((J, 3))
        n_factors = np.zeros(J, np.int64)
        axes = np.zeros((J, 3))
        rest = np.tile(np.eye(3), (J, 1, 1))
        has_rest = np.zeros(J, np.bool_)
        for j, joint in enumerate(self.joints):
            if joint.kind == "free":
                kinds[j] = FREE_EULER if joint.uses_euler() else FREE
            elif joint.kind == "hinge":
                kinds[j], axes[j] = HINGE, self._hinge_axes[j]
            elif joint.kind == "fixed":
                kinds[j] = FIXED
            elif joint.uses_euler():
                kinds[j] = EULER
            else:
                kinds[j] = BALL_EXPMAP
            if joint.uses_euler():
                factors = joint.euler_factors()
                n_factors[j] = len(factors)
                for k, (axis, dof, sign) in enumerate(factors):
                    orders[j, k], factor_dofs[j, k], factor_signs[j, k] = axis, dof, sign
            if joint.rest_rotation is not None:
                rest[j] = np.reshape(joint.rest_rotation, (3, 3))
                has_rest[j] = True
        starts = np.array([block.start for block in self.layout.slices], dtype=np.int64)
        return (self.parents.astype(np.int64), self.offsets, kinds, starts, orders, factor_dofs,
                factor_signs, n_factors, axes, rest, has_rest)

    def forward_kinematics_numpy(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The readable reference of :meth:`forward_kinematics`: vectorised numpy over N,
        one loop over J. Same results to rounding."""
        single = np.ndim(states) == 1
        states = self._states(states)
        n = states.shape[0]
        local = self._local_rotations(states)
        offsets = self.offsets
        world_R: list[np.ndarray] = []
        world_t: list[np.ndarray] = []
        for j, joint in enumerate(self.joints):
            if joint.parent < 0:
                world_R.append(local[j])
                world_t.append(offsets[j] + states[:, self.layout.slices[j]][:, :3])
            else:
                parent_R = world_R[joint.parent]
                fixed = joint.kind == "fixed" and joint.rest_rotation is None
                world_R.append(parent_R if fixed else parent_R @ local[j])
                world_t.append(parent_R @ offsets[j] + world_t[joint.parent])
        transforms = np.empty((n, self.n_joints, 4, 4))
        transforms[..., :3, :3] = np.stack(world_R, axis=1)
        positions = np.stack(world_t, axis=1)
        transforms[..., :3, 3] = positions
        transforms[..., 3, :3] = 0.0
        transforms[..., 3, 3] = 1.0
        if single:
            return transforms[0], positions[0]
        return transforms, positions

    def joint_positions(self, states: np.ndarray) -> np.ndarray:
        """World joint positions (N, J, 3) of states (N, D)."""
        return self.forward_kinematics(states)[1]

    def _states(self, states: np.ndarray) -> np.ndarray:
        arr = np.atleast_2d(np.asarray(states, dtype=np.float64))
        if arr.ndim != 2 or arr.shape[1] != self.layout.size:
            raise InputError(f"states must have shape (N, {self.layout.size}), got "
                             f"{np.shape(states)}")
        return arr
