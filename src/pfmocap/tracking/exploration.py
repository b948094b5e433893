"""Exploration: fresh guesses for one limb of some particles, consistent with the masks.

A limb the silhouettes stop showing (an arm passing in front of the body) is left
behind by the motion model and, once it reappears, cannot be found by a local
search: at the tracking level an arm is 3 px wide, and a misplaced arm scores below
one hidden against the body. So each frame a share of the particles gets one limb
(shoulder and elbow, or hip and knee) drawn uniformly within its joint limits, and
of CANDIDATES such draws the first whose upper and lower segment (4 points: the
middle and end of each) falls inside every camera's mask — inside the visual hull —
is kept. Such a guess costs no "outside" term and covers some of the mask, so where
the true limb sticks out of the body the guesses gather round it. A particle with no
consistent draw keeps its limb.

Those guesses seldom survive the annealing's first layers: only an arm within a few
centimetres of the true one scores above the hidden arm. So :meth:`LimbExploration.
recover_arm` also searches one arm a frame (alternately) on purpose, in the space of
the hull rather than of the joint angles (uniform angle draws inside the hull were
seldom within 10 cm of a raised arm): elbows on a shell round the shoulder (the upper
arm's length, or up to CLAVICLE_REACH less: a raised arm lifts the clavicle and the
shoulder with it), wrists on the forearm's sphere round each, both segments inside
the hull and the wrist OFF_BODY or more from the spine (pelvis to neck) — arms
sticking out of the body, the ones a hidden arm misses. The RECOVERY_SCORED reaching
farthest are reached by a batched Levenberg–Marquardt on the clavicle, shoulder and
elbow (the rest of the pose kept), scored, the best refined by a short local search,
and the arm moves there if that beats the current arm refined by the same search (so
that a refinement is not taken for a lost arm found). Started with a raised arm hanging
inside the torso's silhouette (CMU 01_01, silhouettes alone), the tracker finds it in
1–5 frames in 5 seeds of 5, where the angle draws found it in 1 of 5 within 10 frames.

Where the frame has 2D keypoints, one more candidate joins them: the arm reaching the
elbow and wrist that two or more cameras agree on (triangulated), when the current arm's
elbow or wrist is KEYPOINT_LOST or more from them — also an arm in front of the body,
which the hull cannot tell from the torso. On CMU 131_01 (60 Hz, keypoints) a wrist
lost for 12 frames came back after 2 with it.

The feet have a keypoint candidate too (:meth:`LimbExploration.keypoint_foot`): where
three or more cameras agree on a foot's heel and toe tip and the foot's own landmarks
(:func:`pfmocap.vision.keypoints.landmark_positions`) lie FOOT_LOST or more from them,
the ankle angles that bring them nearest, from a FOOT_GRID × FOOT_GRID grid over the
ankle's limits (no random draw: where the candidate is not taken, the tracker's random
stream is as without it). The tracker takes it only where it scores FOOT_MARGIN above
the current foot: the heels' and toe tips' landmarks are too loose for the likelihood
(they cost 1–3 mm on four wide takes there), but they say where to look. On the wide
benchmark's run, a left foot pointing down where the true one pointed forward (its toe
170–220 mm off for 11 frames) scored 0.3–1.2 below the candidate.
"""

from __future__ import annotations

import numpy as np

from pfmocap.body.retarget import JointPositionFit
from pfmocap.body.skeletons import LEFT_ARM, LEFT_LEG, RIGHT_ARM, RIGHT_LEG
from pfmocap.tracking.collisions import segment_distance
from pfmocap.tracking.search import LocalSearch
from pfmocap.vision.hull import hull_consistent
from pfmocap.vision.keypoints import (
    FOOT_SITES,
    JOINT_LANDMARKS,
    landmark_positions,
    triangulate_landmarks,
)

#: the limbs redrawn (clavicle, wrist, ankle and toe stay), with the joints of their chain
EXPLORED_LIMBS = tuple((chain[:2], chain[:3]) for chain in (LEFT_ARM[1:], RIGHT_ARM[1:],
                                                            LEFT_LEG, RIGHT_LEG))
CANDIDATES = 24  # draws per exploring particle
SEGMENT_FRACTIONS = (0.5, 1.0)  # the points tested along each segment
ELBOW_DIRECTIONS = 400  # the recovery's elbow directions drawn round the shoulder,
MAX_ELBOWS = 60  # of which at most this many inside the hull are kept,
WRIST_DIRECTIONS = 200  # and the wrist directions drawn round each
CLAVICLE_REACH = 0.1  # m: how much nearer the shoulder the clavicle can bring an elbow
IK_ITERATIONS = 8  # Levenberg–Marquardt iterations reaching each candidate arm
RECOVERY_SCORED = 40  # of those inside the hull and off the body, at most this many scored
OFF_BODY = 0.25  # m from the spine: a wrist this far sticks out of the body
KEYPOINT_AGREEMENT = 0.05  # m at their depth: keypoints of an arm's joints that agree
KEYPOINT_LOST = 0.10  # m: an elbow or wrist this far from where they agree is lost
FOOT_LOST = 0.08  # m: a foot whose heel or toe tip is this far from where they agree
FOOT_GRID = 41  # ankle angles tried along each of its two axes
FOOT_MARGIN = 0.3  # how much better (log-likelihood) the candidate foot must score


def _on_sphere(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` directions (n, 3) drawn uniformly on the unit sphere."""
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


class LimbExploration:
    """Draws one limb of chosen particles afresh (see the module's docstring)."""

    def __init__(self, skeleton) -> None:
        self.skeleton = skeleton
        names = skeleton.joint_names
        self.limbs: list[tuple[np.ndarray, list[int]]] = []
        for joints, chain in EXPLORED_LIMBS:
            if not all(name in names for name in chain):
                continue
            dofs = self._bounded_dofs(joints)
            if dofs.size:
                self.limbs.append((dofs, [names.index(name) for name in chain]))
        self.arms = [(self._with_clavicle(dofs, names[chain[0]]), chain)
                     for dofs, chain in self.limbs if names[chain[0]].endswith("shoulder")]
        self._fit = JointPositionFit(skeleton)

    def _with_clavicle(self, dofs: np.ndarray, shoulder: str) -> np.ndarray:
        """An arm's DOFs and its clavicle's (which lifts the shoulder of a raised arm)."""
        clavicle = shoulder.replace("shoulder", "clavicle")
        if clavicle not in self.skeleton.joint_names:
            return dofs
        return np.union1d(self._bounded_dofs([clavicle]), dofs)

    def _bounded_dofs(self, joints) -> np.ndarray:
        """The DOFs of ``joints`` with finite limits on both sides (those drawn uniformly)."""
        layout = self.skeleton.layout
        dofs = self.skeleton.dof_indices(joints)
        return dofs[np.isfinite(layout.lower[dofs]) & np.isfinite(layout.upper[dofs])]

    def _chain_points(self, poses: np.ndarray, chain: list[int]) -> np.ndarray:
        """The tested points (K, 4, 3) of a limb's segments, and the joints (K, J, 3)."""
        joints = self.skeleton.joint_positions(poses)
        ends = joints[:, chain]
        points = np.stack([ends[:, s] + f * (ends[:, s + 1] - ends[:, s])
                           for s in range(len(chain) - 1) for f in SEGMENT_FRACTIONS], axis=1)
        return points, joints

    def recover_arm(self, pose: np.ndarray, arm: int, score, rng: np.random.Generator,
                    cameras, masks, n_particles: int = 100, n_layers: int = 4,
                    keypoints: np.ndarray | None = None) -> tuple[np.ndarray, float] | None:
        """Arm ``arm`` (0 left, 1 right) of ``pose`` searched afresh among draws inside
        the visual hull that stick out of the body, and the arm reaching the elbow and
        wrist triangulated from the frame's ``keypoints`` (C, 33, 3; None: none) where two
        or more cameras agree on them; (pose, score) if that beats the current arm
        refined alike, by ``score`` (poses (N, D) → (N,)), else None."""
        names = self.skeleton.joint_names
        if arm >= len(self.arms):
            return None
        dofs, chain = self.arms[arm]
        candidates = [self._keypoint_arm(pose, dofs, chain, cameras, keypoints)]
        if masks is not None and any(m is not None for m in masks) \
                and "pelvis" in names and "neck" in names:
            candidates.append(self._arm_candidates(pose, dofs, chain, rng, cameras, masks))
        candidates = np.concatenate(candidates)
        if len(candidates) == 0:
            return None
        scores = score(candidates)
        start = candidates[int(np.argmax(scores))]
        search = LocalSearch(score, self.skeleton, rng, n_particles, n_layers)
        found, found_score = search.run_scored(start, dofs, np.full(len(dofs), 0.1))
        # fair: the current arm refined alike must not do as well (else it is refinement,
        # which the tracker does itself, not a lost arm found)
        _, kept_score = search.run_scored(pose, dofs, np.full(len(dofs), 0.1))
        current = max(float(score(pose[None])[0]), kept_score)
        return (found, found_score) if found_score > current else None

    def _keypoint_arm(self, pose, dofs, chain, cameras, keypoints) -> np.ndarray:
        """The pose (1, D) with its arm reaching the elbow and wrist that two or more
        cameras' ``keypoints`` agree on (within KEYPOINT_AGREEMENT), by Levenberg–Marquardt
        on the arm's DOFs; none (0, D) without both, or where the arm's elbow and wrist
        are both within KEYPOINT_LOST of them already."""
        names = self.skeleton.joint_names
        wanted = {names[j]: JOINT_LANDMARKS[names[j]] for j in chain[1:]
                  if names[j] in JOINT_LANDMARKS}
        found = triangulate_landmarks(keypoints, cameras, 2, KEYPOINT_AGREEMENT, wanted) \
            if len(wanted) == 2 else {}
        if len(found) < 2:
            return np.empty((0, len(pose)))
        targets = self.skeleton.joint_positions(pose[None])
        if max(np.linalg.norm(targets[0, j] - found[names[j]]) for j in chain[1:]) \
                < KEYPOINT_LOST:  # the arm is where the keypoints say: nothing to recover
            return np.empty((0, len(pose)))
        for j in chain[1:]:
            targets[0, j] = found[names[j]]
        return self._fit.solve_batch(pose[None], targets, IK_ITERATIONS, dofs)

    def keypoint_foot(self, pose: np.ndarray, side: str, cameras,
                      keypoints: np.ndarray | None) -> np.ndarray | None:
        """The pose with the ``side`` ("l" or "r") foot's ankle angles bringing its heel and
        toe tip nearest where three or more cameras' ``keypoints`` agree on them (within
        KEYPOINT_AGREEMENT), from a grid over the ankle's limits; None without both, or
        where both are within FOOT_LOST of the foot's own already."""
        sites = [f"{side}_heel", f"{side}_toe_tip"]
        ankle = f"{side}_ankle"
        if keypoints is None or not {ankle, f"{side}_toe"} <= set(self.skeleton.joint_names):
            return None
        found = triangulate_landmarks(keypoints, cameras, 3, KEYPOINT_AGREEMENT,
                                      {name: FOOT_SITES[name][1] for name in sites})
        if len(found) < 2:
            return None
        target = np.stack([found[name] for name in sites])
        transforms, joints = self.skeleton.forward_kinematics(pose[None])
        if np.linalg.norm(landmark_positions(self.skeleton, transforms, joints, sites)[0]
                          - target, axis=-1).max() < FOOT_LOST:
            return None
        dofs = self._bounded_dofs([ankle])
        layout = self.skeleton.layout
        axes = [np.linspace(layout.lower[d], layout.upper[d], FOOT_GRID) for d in dofs]
        candidates = np.repeat(pose[None], FOOT_GRID ** len(dofs), axis=0)
        candidates[:, dofs] = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(
            -1, len(dofs))
        transforms, joints = self.skeleton.forward_kinematics(candidates)
        misses = np.linalg.norm(landmark_positions(self.skeleton, transforms, joints, sites)
                                - target, axis=-1).max(axis=1)
        return candidates[int(np.argmin(misses))]

    def _arm_candidates(self, pose, dofs, chain, rng, cameras, masks) -> np.ndarray:
        """Poses (K, D) of the arm placed where the visual hull has room for it, sticking
        out of the body: elbows on the sphere of the upper arm's length round the
        shoulder (or up to CLAVICLE_REACH nearer, the clavicle raised), wrists on the
        forearm's round each elbow, both segments inside the hull, the wrist OFF_BODY or
        more from the spine, the RECOVERY_SCORED reaching farthest; each pair reached by
        Levenberg–Marquardt on the arm's DOFs, the rest of the pose kept."""
        names = self.skeleton.joint_names
        joints = self.skeleton.joint_positions(pose[None])[0]
        shoulder, elbow, wrist = (joints[j] for j in chain)
        upper_arm, forearm = np.linalg.norm(elbow - shoulder), np.linalg.norm(wrist - elbow)
        # the clavicle moves the shoulder by up to CLAVICLE_REACH: elbows in a shell
        reach = upper_arm - rng.uniform(0.0, CLAVICLE_REACH, (ELBOW_DIRECTIONS, 1))
        directions = _on_sphere(rng, ELBOW_DIRECTIONS)
        elbows = shoulder + reach * directions
        inside = hull_consistent(np.concatenate([shoulder + 0.5 * reach * directions,
                                                 elbows]), cameras, masks)
        elbows = elbows[inside.reshape(2, -1).all(axis=0)][:MAX_ELBOWS]
        if len(elbows) == 0:
            return np.empty((0, len(pose)))
        directions = _on_sphere(rng, len(elbows) * WRIST_DIRECTIONS).reshape(
            len(elbows), WRIST_DIRECTIONS, 3)
        wrists = elbows[:, None] + forearm * directions
        middles = elbows[:, None] + 0.5 * forearm * directions
        inside = hull_consistent(np.concatenate([middles, wrists], axis=1).reshape(-1, 3),
                                 cameras, masks).reshape(len(elbows), 2 * WRIST_DIRECTIONS)
        inside = inside[:, :WRIST_DIRECTIONS] & inside[:, WRIST_DIRECTIONS:]
        pelvis, neck = joints[names.index("pelvis")], joints[names.index("neck")]
        flat = wrists.reshape(-1, 3)
        reach = segment_distance(flat, flat, np.repeat(pelvis[None], len(flat), axis=0),
                                 np.repeat(neck[None], len(flat), axis=0))
        pairs = np.flatnonzero(inside.reshape(-1) & (reach > OFF_BODY))
        pairs = pairs[np.argsort(reach[pairs])[::-1]][:RECOVERY_SCORED]
        if len(pairs) == 0:
            return np.empty((0, len(pose)))
        targets = np.repeat(joints[None], len(pairs), axis=0)
        targets[:, chain[1]] = elbows[pairs // WRIST_DIRECTIONS]
        targets[:, chain[2]] = flat[pairs]
        return self._fit.solve_batch(np.repeat(pose[None], len(pairs), axis=0), targets,
                                     IK_ITERATIONS, dofs)

    def draw(self, particles: np.ndarray, group: np.ndarray, n_explore: int,
             rng: np.random.Generator, cameras=None, masks=None) -> np.ndarray:
        """Particles (N, ≥ D) with ``n_explore`` of them (never the first: the last best
        pose) given one limb of ``group`` afresh; with ``masks`` (one per camera, or None)
        only draws inside the visual hull are kept, otherwise any uniform draw."""
        limbs = [(dofs, chain) for dofs, chain in self.limbs if np.isin(dofs, group).all()]
        n_explore = min(n_explore, len(particles) - 1)
        if not limbs or n_explore <= 0:
            return particles
        particles = particles.copy()
        d = self.skeleton.layout.size
        lower, upper = self.skeleton.layout.lower, self.skeleton.layout.upper
        rows = 1 + rng.choice(len(particles) - 1, size=n_explore, replace=False)
        which = rng.integers(len(limbs), size=n_explore)
        tested = masks is not None and any(m is not None for m in masks)
        draws = CANDIDATES if tested else 1
        for k, (dofs, chain) in enumerate(limbs):
            chosen = rows[which == k]
            if chosen.size == 0:
                continue
            candidates = np.repeat(particles[chosen, :d], draws, axis=0)
            candidates[:, dofs] = rng.uniform(lower[dofs], upper[dofs],
                                              (len(candidates), len(dofs)))
            if not tested:
                particles[np.ix_(chosen, dofs)] = candidates[:, dofs]
                continue
            points, _ = self._chain_points(candidates, chain)
            ok = hull_consistent(points.reshape(-1, 3), cameras, masks).reshape(
                len(chosen), draws, points.shape[1]).all(axis=2)
            found = ok.any(axis=1)
            first = ok.argmax(axis=1)
            picked = candidates.reshape(len(chosen), draws, d)[np.arange(len(chosen)), first]
            particles[np.ix_(chosen[found], dofs)] = picked[found][:, dofs]
        return particles
