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
recover_arm` also searches one arm a frame (alternately) on purpose: of RECOVERY_DRAWS
uniform draws of the shoulder it keeps those whose upper arm lies inside the visual
hull, draws ELBOWS_EACH elbows for each, and keeps the arms inside the hull whose
wrist reaches OFF_BODY or more from the spine (pelvis to neck) — arms sticking out of
the body, the ones a hidden arm misses —, scores them, refines the best by a short
local search, and moves the arm there if that beats the current arm refined by the
same search (so that a refinement is not taken for a lost arm found).
"""

from __future__ import annotations

import numpy as np

from pfmocap.tracking.collisions import segment_distance
from pfmocap.tracking.search import LocalSearch

#: the limbs redrawn (clavicle, wrist, ankle and toe stay), with the joints of their chain
EXPLORED_LIMBS = ((("l_shoulder", "l_elbow"), ("l_shoulder", "l_elbow", "l_wrist")),
                  (("r_shoulder", "r_elbow"), ("r_shoulder", "r_elbow", "r_wrist")),
                  (("l_hip", "l_knee"), ("l_hip", "l_knee", "l_ankle")),
                  (("r_hip", "r_knee"), ("r_hip", "r_knee", "r_ankle")))
CANDIDATES = 24  # draws per exploring particle
SEGMENT_FRACTIONS = (0.5, 1.0)  # the points tested along each segment
RECOVERY_DRAWS = 2000  # shoulder draws a frame for the recovery search (and at most as
ELBOWS_EACH = 20  # many elbow draws: this many for each shoulder whose upper arm fits)
RECOVERY_SCORED = 40  # of those inside the hull and off the body, at most this many scored
OFF_BODY = 0.25  # m from the spine: a wrist this far sticks out of the body


def hull_consistent(points: np.ndarray, cameras, masks) -> np.ndarray:
    """(N,) whether each world point (N, 3) falls on the mask of every camera whose
    picture it projects into (cameras without a mask, or not seeing it, do not object)."""
    ok = np.ones(len(points), dtype=bool)
    for camera, mask in zip(cameras, masks, strict=True):
        if mask is None:
            continue
        pixels = camera.project(points)
        height, width = mask.shape
        with np.errstate(invalid="ignore"):
            x, y = np.floor(pixels[:, 0] + 0.5), np.floor(pixels[:, 1] + 0.5)
            seen = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (x < width) & (y >= 0) \
                & (y < height)
        ok[seen] &= mask[y[seen].astype(int), x[seen].astype(int)].astype(bool)
    return ok


class LimbExploration:
    """Draws one limb of chosen particles afresh (see the module's docstring)."""

    def __init__(self, skeleton) -> None:
        self.skeleton = skeleton
        names, layout = skeleton.joint_names, skeleton.layout
        self.limbs: list[tuple[np.ndarray, list[int]]] = []
        for joints, chain in EXPLORED_LIMBS:
            if not all(name in names for name in chain):
                continue
            dofs = skeleton.dof_indices(joints)
            dofs = dofs[np.isfinite(layout.lower[dofs]) & np.isfinite(layout.upper[dofs])]
            if dofs.size:
                self.limbs.append((dofs, [names.index(name) for name in chain]))
        self.arms = [(dofs, chain) for dofs, chain in self.limbs
                     if names[chain[0]].endswith("shoulder")]

    def _chain_points(self, poses: np.ndarray, chain: list[int]) -> np.ndarray:
        """The tested points (K, 4, 3) of a limb's segments, and the joints (K, J, 3)."""
        joints = self.skeleton.joint_positions(poses)
        ends = joints[:, chain]
        points = np.stack([ends[:, s] + f * (ends[:, s + 1] - ends[:, s])
                           for s in range(len(chain) - 1) for f in SEGMENT_FRACTIONS], axis=1)
        return points, joints

    def recover_arm(self, pose: np.ndarray, arm: int, score, rng: np.random.Generator,
                    cameras, masks, n_particles: int = 100,
                    n_layers: int = 4) -> tuple[np.ndarray, float] | None:
        """Arm ``arm`` (0 left, 1 right) of ``pose`` searched afresh among draws inside
        the visual hull that stick out of the body; (pose, score) if that beats the
        current arm refined alike, by ``score`` (poses (N, D) → (N,)), else None."""
        names = self.skeleton.joint_names
        if arm >= len(self.arms) or masks is None or all(m is None for m in masks) \
                or "pelvis" not in names or "neck" not in names:
            return None
        dofs, chain = self.arms[arm]
        layout = self.skeleton.layout
        lower, upper = layout.lower, layout.upper
        upper_arm = np.intersect1d(dofs, self.skeleton.dof_indices([names[chain[0]]]))
        forearm = np.setdiff1d(dofs, upper_arm)
        # in two stages: shoulders whose upper arm lies in the hull, then elbows for them
        draws = np.repeat(pose[None], RECOVERY_DRAWS, axis=0)
        draws[:, upper_arm] = rng.uniform(lower[upper_arm], upper[upper_arm],
                                          (RECOVERY_DRAWS, len(upper_arm)))
        points, _ = self._chain_points(draws, chain[:2])
        inside = hull_consistent(points.reshape(-1, 3), cameras, masks).reshape(
            RECOVERY_DRAWS, -1).all(axis=1)
        shoulders = draws[inside][:RECOVERY_DRAWS // ELBOWS_EACH]
        if len(shoulders) == 0:
            return None
        draws = np.repeat(shoulders, ELBOWS_EACH, axis=0)
        draws[:, forearm] = rng.uniform(lower[forearm], upper[forearm],
                                        (len(draws), len(forearm)))
        points, joints = self._chain_points(draws, chain)
        inside = hull_consistent(points.reshape(-1, 3), cameras, masks).reshape(
            len(draws), -1).all(axis=1)
        pelvis, neck = names.index("pelvis"), names.index("neck")
        wrist = joints[:, chain[-1]]
        reach = segment_distance(wrist, wrist, joints[:, pelvis], joints[:, neck])
        candidates = draws[inside & (reach > OFF_BODY)][:RECOVERY_SCORED]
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
