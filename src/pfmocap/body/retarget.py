"""Retargeting real motion capture onto a pfmocap skeleton.

The skeleton takes the clip subject's proportions from the clip's own zero
pose (every rotation channel at 0: a T-pose facing -y in BVH files, like our
rest pose), then its state is fitted to every frame by damped Gauss–Newton
(Levenberg–Marquardt) on the joint positions: warm-started from the previous
frame, clipped to the joint limits, ball joints in exponential map kept at
|v| ≤ π. The Jacobian comes from one batched forward-kinematics call.

Feet are levelled first: capture skeletons place the toe joint differently (the
Bandai clips' ankle→toe vector points 40° below the horizontal on a planted foot,
CMU's 11–17°, ours 19.5°), and fitted point for point that difference becomes a
constant ankle bend — a subject standing on tiptoe. So each toe target is turned
about the ankle, in the plane of shin and foot, by the clip's planted-foot
elevation minus the skeleton's rest elevation (:func:`foot_pitch_corrections`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from pfmocap.body.skeleton import Skeleton
from pfmocap.errors import InputError
from pfmocap.geometry.rotations import matrix_to_euler, matrix_to_expmap, reparameterise_expmap


class MocapClip(Protocol):
    """What retargeting reads of a motion-capture clip (:class:`pfmocap.io.bvh.BvhClip` is
    one): its joints' names, frames and world positions (metres, z up)."""

    joint_names: list[str]
    source: str

    @property
    def n_frames(self) -> int: ...

    def joint_index(self, name: str) -> int: ...

    def positions(self, frames=None) -> np.ndarray: ...

_LIMBS = {"clavicle": "Shoulder", "shoulder": "UpperArm", "elbow": "LowerArm", "wrist": "Hand",
          "hip": "UpperLeg", "knee": "LowerLeg", "ankle": "Foot", "toe": "Toes"}

#: Names of the standard skeleton's joints in the BVH skeletons of the shared data.
JOINT_MAPS: dict[str, dict[str, str]] = {
    "cmu": {  # CMU, cgspeed conversion (subjects 01 …)
        "pelvis": "Hips", "spine": "Spine", "thorax": "Spine1", "neck": "Neck", "head": "Head",
        **{f"{s}_{j}": f"{side}{name}" for s, side in (("l", "Left"), ("r", "Right"))
           for j, name in (("clavicle", "Shoulder"), ("shoulder", "Arm"),
                           ("elbow", "ForeArm"), ("wrist", "Hand"), ("hip", "UpLeg"),
                           ("knee", "Leg"), ("ankle", "Foot"), ("toe", "ToeBase"))},
    },
    "cmu-131": {  # CMU, the naming of subject 131's files
        "pelvis": "Hips", "spine": "Chest", "thorax": "Chest2", "neck": "lowerneck",
        "head": "Head",
        **{f"{s}_{j}": f"{side}{name}" for s, side in (("l", "Left"), ("r", "Right"))
           for j, name in (("clavicle", "Collar"), ("shoulder", "Shoulder"),
                           ("elbow", "Elbow"), ("wrist", "Wrist"), ("hip", "Hip"),
                           ("knee", "Knee"), ("ankle", "Ankle"), ("toe", "Toe"))},
    },
    "bandai": {  # Bandai Namco Research Motion Dataset
        "pelvis": "Hips", "spine": "Spine", "thorax": "Chest", "neck": "Neck", "head": "Head",
        **{f"{s}_{j}": f"{name}_{s.upper()}" for s in ("l", "r") for j, name in _LIMBS.items()},
    },
}


@dataclass
class RetargetResult:
    """States (T, D) of the fitted skeleton, the targets (T, J, 3) it was fitted to (the
    clip's joints, feet levelled), the residual of every joint in mm, and the feet's
    corrections in degrees."""

    states: np.ndarray
    skeleton: Skeleton
    residuals_mm: np.ndarray
    joint_map: dict[str, str]
    iterations: np.ndarray
    targets: np.ndarray | None = None
    foot_corrections_deg: dict[str, float] = field(default_factory=dict)

    @property
    def mean_residual_mm(self) -> float:
        """Mean distance (mm) between fitted and captured joints over frames and joints."""
        return float(self.residuals_mm.mean())

    @property
    def per_joint_mm(self) -> dict[str, float]:
        """Mean residual of each mapped joint (mm)."""
        names = self.skeleton.joint_names
        return {names[j]: float(v) for j, v in enumerate(self.residuals_mm.mean(axis=0))}


def choose_joint_map(skeleton: Skeleton, clip: MocapClip) -> dict[str, str]:
    """The built-in map whose clip names all exist in ``clip``; else a clear error."""
    available = set(clip.joint_names)
    best_name, best_missing = "", None
    for name, mapping in JOINT_MAPS.items():
        wanted = {mapping[j] for j in skeleton.joint_names if j in mapping}
        missing = sorted(wanted - available)
        unmapped = [j for j in skeleton.joint_names if j not in mapping]
        if not missing and not unmapped:
            return mapping
        if best_missing is None or len(missing) < len(best_missing):
            best_name, best_missing = name, missing
    raise InputError(
        f"{clip.source or 'the clip'}: no built-in joint map fits its skeleton (closest: "
        f"{best_name!r}, whose joints {', '.join(best_missing or [])} are not in the clip); "
        f"pass joint_map= with the clip's names for {', '.join(skeleton.joint_names)}")


def fit_skeleton(skeleton: Skeleton, clip: MocapClip, joint_map: dict[str, str],
                 n_samples: int = 50) -> Skeleton:
    """``skeleton`` with the clip subject's proportions, measured on the clip's frames.

    A joint with one child keeps the template's bone direction and takes the
    median bone length; a joint with several (pelvis: spine and hips; thorax:
    neck and clavicles) is a rigid group whose shape is averaged over the
    sampled frames and turned onto the template's by the Kabsch rotation.
    """
    frames = np.unique(np.linspace(0, clip.n_frames - 1, min(n_samples, clip.n_frames)).astype(int))
    columns = [clip.joint_index(joint_map[name]) for name in skeleton.joint_names]
    positions = clip.positions(frames)[:, columns]  # (S, J, 3)
    template = skeleton.offsets
    offsets = template.copy()
    parents = skeleton.parents
    if template[0, 2] != 0.0:  # a root standing at its height keeps the subject's pelvis height
        offsets[0] = template[0] * np.median(positions[:, 0, 2]) / template[0, 2]
    for p in range(skeleton.n_joints):
        children = np.flatnonzero(parents == p)
        if children.size == 0:
            continue
        vectors = positions[:, children] - positions[:, p:p + 1]  # (S, C, 3)
        if children.size == 1:
            length = np.median(np.linalg.norm(vectors[:, 0], axis=-1))
            offsets[children[0]] = template[children[0]] / np.linalg.norm(
                template[children[0]]) * length
            continue
        reference = vectors[0]
        aligned = [v @ _kabsch(v, reference).T for v in vectors]
        shape = np.mean(aligned, axis=0)
        rotation = _kabsch(shape, template[children])
        offsets[children] = shape @ rotation.T
    return skeleton.with_offsets(offsets)


FOOT_JOINTS = {side: (f"{side}_knee", f"{side}_ankle", f"{side}_toe") for side in ("l", "r")}
PLANTED_QUANTILE, PLANTED_MARGIN = 0.2, 0.01  # an ankle this low (m above it) is on the floor


def _elevation(vectors: np.ndarray) -> np.ndarray:
    """Angle (rad) of vectors (…, 3) above the horizontal plane (z up)."""
    return np.arctan2(vectors[..., 2], np.linalg.norm(vectors[..., :2], axis=-1))


def foot_pitch_corrections(skeleton: Skeleton, clip: MocapClip, joint_map: dict[str, str],
                           n_samples: int = 200) -> dict[str, float]:
    """Per side, the turn (rad, + raises the toe) that gives the clip's planted foot the
    skeleton's rest elevation of ankle→toe.

    Planted: the sampled frames whose ankle is within PLANTED_MARGIN of its lowest
    PLANTED_QUANTILE of heights; their median elevation is the clip's.
    """
    names = skeleton.joint_names
    rest = skeleton.joint_positions(skeleton.rest_state()[None])[0]
    frames = np.unique(np.linspace(0, clip.n_frames - 1, min(n_samples, clip.n_frames)).astype(int))
    positions = clip.positions(frames)
    out = {}
    for side, (_, ankle, toe) in FOOT_JOINTS.items():
        if ankle not in names or toe not in names:
            continue
        a, t = clip.joint_index(joint_map[ankle]), clip.joint_index(joint_map[toe])
        height = positions[:, a, 2]
        planted = height <= np.quantile(height, PLANTED_QUANTILE) + PLANTED_MARGIN
        clip_elevation = float(np.median(_elevation(positions[planted, t] - positions[planted, a])))
        ours = float(_elevation(rest[names.index(toe)] - rest[names.index(ankle)]))
        out[side] = ours - clip_elevation
    return out


def level_feet(targets: np.ndarray, names: list[str], corrections: dict[str, float]
               ) -> np.ndarray:
    """Targets (T, J, 3) with each toe turned about its ankle by its side's correction,
    towards the knee (+) or away, in the plane of shin and foot."""
    out = np.array(targets, dtype=np.float64)
    for side, angle in corrections.items():
        knee, ankle, toe = (names.index(n) for n in FOOT_JOINTS[side])
        foot = out[:, toe] - out[:, ankle]
        length = np.linalg.norm(foot, axis=-1, keepdims=True)
        along = foot / np.maximum(length, 1e-12)
        up_shin = out[:, knee] - out[:, ankle]
        across = up_shin - np.sum(up_shin * along, axis=-1, keepdims=True) * along
        norm = np.linalg.norm(across, axis=-1, keepdims=True)
        ok = norm[:, 0] > 1e-9  # a foot along the shin has no plane to turn in
        across = across / np.maximum(norm, 1e-12)
        turned = length * (np.cos(angle) * along + np.sin(angle) * across)
        out[ok, toe] = out[ok, ankle] + turned[ok]
    return out


def _kabsch(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The rotation R minimising Σ |R sᵢ - tᵢ|² (vectors from a common origin)."""
    s, t = source, target
    u, _, vt = np.linalg.svd(t.T @ s)
    d = np.sign(np.linalg.det(u @ vt))
    return u @ np.diag([1.0, 1.0, d]) @ vt


class JointPositionFit:
    """Levenberg–Marquardt on joint positions with a batched finite-difference Jacobian."""

    def __init__(self, skeleton: Skeleton, step: float = 1e-6) -> None:
        self.skeleton = skeleton
        layout = skeleton.layout
        self.lower, self.upper = layout.lower, layout.upper
        self.step = step
        self.expmap_blocks = [layout.slices[j] for j, joint in enumerate(skeleton.joints)
                              if joint.kind == "ball" and joint.parameterisation == "expmap"]
        if not skeleton.joints[0].uses_euler():
            root = layout.slices[0]
            self.expmap_blocks.append(slice(root.start + 3, root.stop))
        self.probe = np.vstack([np.zeros(layout.size), step * np.eye(layout.size)])

    def _project(self, x: np.ndarray, bounded: bool) -> np.ndarray:
        for block in self.expmap_blocks:
            x[block] = reparameterise_expmap(x[block])
        return np.clip(x, self.lower, self.upper) if bounded else x

    def cost(self, x: np.ndarray, target: np.ndarray) -> float:
        """Σ |FK(x) - target|² over the joints."""
        return float(np.sum((self.skeleton.joint_positions(x[None])[0] - target) ** 2))

    def solve(self, x: np.ndarray, target: np.ndarray, max_iter: int,
              tolerance: float = 1e-4, bounded: bool = True,
              free: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        """Refine x; stop when the cost falls by less than ``tolerance`` of itself or
        the joints are within 0.1 mm RMS of the target. ``free``: the state indices that
        may move (default all)."""
        good_enough = target.shape[0] * 1e-8  # (0.1 mm)² per joint
        damping = 1e-3
        free = np.arange(len(x)) if free is None else np.asarray(free, dtype=int)
        probe = self.probe if len(free) == len(x) else np.vstack(
            [np.zeros(len(x)), self.probe[1 + free]])
        lower, upper = self.lower[free], self.upper[free]
        positions = self.skeleton.joint_positions(x[None])[0]
        cost = float(np.sum((positions - target) ** 2))
        for iteration in range(1, max_iter + 1):
            batch = self.skeleton.joint_positions(x + probe)
            residual = (batch[0] - target).reshape(-1)
            jacobian = (batch[1:] - batch[0]).reshape(len(free), -1) / self.step  # (F, 3J)
            hessian = jacobian @ jacobian.T
            gradient = jacobian @ residual
            if bounded:  # DOFs held at a limit by the gradient stay there (active set)
                at = x[free]
                held = ((at <= lower) & (gradient > 0)) | ((at >= upper) & (gradient < 0))
                if held.any():
                    hessian[held, :] = 0.0
                    hessian[:, held] = 0.0
                    hessian[held, held] = 1.0
                    gradient = np.where(held, 0.0, gradient)
            while True:
                system = hessian + damping * (np.diag(np.diag(hessian))
                                              + 1e-9 * np.eye(len(free)))
                delta = -np.linalg.solve(system, gradient)
                moved = x.copy()
                moved[free] += delta
                candidate = self._project(moved, bounded)
                new_positions = self.skeleton.joint_positions(candidate[None])[0]
                new_cost = float(np.sum((new_positions - target) ** 2))
                if new_cost <= cost or damping > 1e8:
                    break
                damping *= 10.0
            improvement = cost - new_cost
            if new_cost <= cost:
                x, cost = candidate, new_cost
                damping = max(damping / 10.0, 1e-9)
            if (improvement <= tolerance * max(cost, 1e-12) or cost < good_enough
                    or np.abs(delta).max() < 1e-9):
                return x, iteration
        return x, max_iter


    def solve_batch(self, xs: np.ndarray, targets: np.ndarray, iterations: int,
                    free: np.ndarray) -> np.ndarray:
        """Many fits at once: states ``xs`` (K, D) moved along ``free`` towards joint
        ``targets`` (K, J, 3) by ``iterations`` Levenberg–Marquardt steps, each candidate
        with its own damping (a step that raises its cost is refused and the damping
        raised), within the joint limits."""
        xs = np.array(xs, dtype=float)
        free = np.asarray(free, dtype=int)
        n, f = len(xs), len(free)
        probe = self.probe[1 + free][:, :]  # (F, D)
        damping = np.full(n, 1e-3)
        cost = np.sum((self.skeleton.joint_positions(xs) - targets) ** 2, axis=(1, 2))
        for _ in range(iterations):
            batch = self.skeleton.joint_positions(
                np.concatenate([xs[:, None], xs[:, None] + probe[None]], axis=1).reshape(
                    n * (f + 1), -1)).reshape(n, f + 1, -1)
            residual = batch[:, 0] - targets.reshape(n, -1)  # (K, 3J)
            jacobian = (batch[:, 1:] - batch[:, :1]) / self.step  # (K, F, 3J)
            hessian = jacobian @ jacobian.transpose(0, 2, 1)
            gradient = np.einsum("kfr,kr->kf", jacobian, residual)
            diagonal = np.einsum("kff->kf", hessian)
            system = hessian + (damping[:, None] * (diagonal + 1e-9))[:, :, None] * np.eye(f)
            delta = -np.linalg.solve(system, gradient[:, :, None])[:, :, 0]
            moved = xs.copy()
            moved[:, free] += delta
            for block in self.expmap_blocks:
                moved[:, block] = reparameterise_expmap(moved[:, block])
            moved = np.clip(moved, self.lower, self.upper)
            new_cost = np.sum((self.skeleton.joint_positions(moved) - targets) ** 2, axis=(1, 2))
            better = new_cost <= cost
            xs[better], cost[better] = moved[better], new_cost[better]
            damping = np.where(better, np.maximum(damping / 10.0, 1e-9), damping * 10.0)
        return xs


def _ancestor_dofs(skeleton: Skeleton, joint: int) -> np.ndarray:
    """State indices of the rotational DOFs of ``joint``'s ancestors (root excluded)."""
    indices: list[int] = []
    j = skeleton.parents[joint]
    while j > 0:
        block = skeleton.layout.slices[j]
        indices += range(block.start, block.stop)
        j = skeleton.parents[j]
    return np.array(sorted(indices), dtype=int)


def retarget_clip(clip: MocapClip, skeleton: Skeleton, joint_map: dict[str, str] | None = None,
                  frames: slice | np.ndarray | None = None, max_iter: int = 20,
                  restart_mm: float = 50.0, n_restarts: int = 8,
                  feet: bool = True) -> RetargetResult:
    """Fit ``skeleton`` to ``clip``: its bone lengths, then its state at every frame.

    ``joint_map`` maps the skeleton's joint names to the clip's (None: a built-in
    map chosen from the clip's names). A frame whose worst joint stays more
    than ``restart_mm`` off is fitted again ``n_restarts`` times from random
    turns of that joint's ancestors (seeded, so runs repeat). ``feet``: level the
    feet first (see the module's docstring). Returns states (T, D), the fitted
    skeleton, the targets and the residuals (T, J) in mm against them.
    """
    joint_map = choose_joint_map(skeleton, clip) if joint_map is None else joint_map
    missing = [name for name in skeleton.joint_names if name not in joint_map]
    if missing:
        raise InputError(f"joint_map gives no clip joint for {', '.join(missing)}")
    if isinstance(frames, int | np.integer):
        raise InputError("frames selects several frames: a slice or an index array, not "
                         f"{frames!r}")
    fitted = fit_skeleton(skeleton, clip, joint_map)
    columns = [clip.joint_index(joint_map[name]) for name in fitted.joint_names]
    targets = clip.positions(frames)[:, columns]
    if len(targets) == 0:
        raise InputError(f"{clip.source or 'the clip'}: frames {frames!r} selects no frame")
    corrections = foot_pitch_corrections(fitted, clip, joint_map) if feet else {}
    targets = level_feet(targets, fitted.joint_names, corrections)
    solver = JointPositionFit(fitted)
    layout = fitted.layout
    x = fitted.rest_state()
    rest = fitted.joint_positions(x[None])[0]
    torso = [fitted.joint_index(n) for n in ("pelvis", "l_hip", "r_hip", "spine", "thorax")
             if n in fitted.joint_names]
    root_rotation = _kabsch(rest[torso] - rest[0], targets[0][torso] - targets[0][0])
    root = fitted.joints[0]
    if not root.uses_euler():
        x[3:6] = matrix_to_expmap(root_rotation)
    elif not root.factors:
        x[3:6] = matrix_to_euler(root_rotation, root.order.upper())
    # a root with explicit factors starts unturned; the first frame's 200 iterations turn it
    x[:3] = targets[0][0] - rest[0]
    x = np.clip(x, layout.lower, layout.upper)
    states = np.empty((len(targets), layout.size))
    iterations = np.empty(len(targets), dtype=int)
    worst_allowed = (restart_mm / 1000.0) ** 2
    rng = np.random.default_rng(0)
    for t, target in enumerate(targets):
        x, iterations[t] = solver.solve(x, target, max_iter=200 if t == 0 else max_iter)
        errors = np.sum((fitted.joint_positions(x[None])[0] - target) ** 2, axis=-1)
        if errors.max() > worst_allowed:
            # a local minimum (e.g. after a jump of the limbs): restart the rotations of the
            # worst joint's ancestors from random turns and keep the best fit
            chain = _ancestor_dofs(fitted, int(np.argmax(errors)))
            best, best_cost = x, solver.cost(x, target)
            for _ in range(n_restarts):
                trial = x.copy()
                trial[chain] += rng.normal(0.0, 1.0, chain.size)
                trial, used = solver.solve(np.clip(trial, layout.lower, layout.upper), target,
                                           max_iter=100)
                iterations[t] += used
                cost = solver.cost(trial, target)
                if cost < best_cost:
                    best, best_cost = trial, cost
            x = best
        states[t] = x
    residuals = np.linalg.norm(fitted.joint_positions(states) - targets, axis=-1) * 1000.0
    return RetargetResult(states=states, skeleton=fitted, residuals_mm=residuals,
                          joint_map=joint_map, iterations=iterations, targets=targets,
                          foot_corrections_deg={side: float(np.degrees(angle))
                                                for side, angle in corrections.items()})
