"""A last polish of the initialised subject: shape and poses together, on the whole mesh.

The initialiser's searches score the body's ring chain, whose silhouettes fall short of
the mesh's (IoU 0.92 at the truth), so a pair of wrong shape and pose can explain the
masks as well as the truth does; scored on the mesh at full resolution the truth stands
far above (design notes). Shape and pose trade along ridges, so they are searched
together, by CMA-ES with a full covariance (:class:`pfmocap.smc.cma.CMA`), which learns
those ridges: the first ``n_shape`` shape components and every frame's pose, from the
subject found, each dimension's step set by its kind, under the shape prior N(0, I) and
standing on the floor. ~2 ms an evaluation at level 0 (a generation's in threads).
"""

from __future__ import annotations

import numpy as np

from pfmocap.likelihood.mesh import MeshLikelihood
from pfmocap.smc.cma import CMA
from pfmocap.tracking.floor import FLOOR_SIGMA
from pfmocap.tracking.refine import refine_pose

#: CMA-ES's steps: of a shape component, and of a pose's translation (m), root rotation
#: and joint angles (rad)
SHAPE_STEP = 0.15
POSE_STEPS = (0.006, 0.009, 0.024)
POLISH_LEVEL = 0  # the full pictures: at level 1 the mesh hardly tells the truth apart
POPULATION = 16


def polish_subject(session, model, beta: np.ndarray, states: dict, observations: dict,
                   n_shape: int, evaluations: int, seed: int = 0
                   ) -> tuple[np.ndarray, dict, float, float]:
    """(shape, states, score before, score after): ``beta``'s first ``n_shape``
    components and the poses ``states`` (frame → state) searched together by CMA-ES for
    ``evaluations`` mesh scores; the start is kept unless beaten."""
    frames = list(states)
    likelihood = MeshLikelihood(model, session.cameras, POLISH_LEVEL, FLOOR_SIGMA)
    size = len(states[frames[0]])
    layout = model.skeleton_for(beta).layout
    lower, upper = layout.lower, layout.upper

    def unpack(x: np.ndarray) -> tuple[np.ndarray, dict]:
        shape = beta.copy()
        shape[:n_shape] = x[:n_shape]
        poses = x[n_shape:].reshape(len(frames), size)
        return shape, {t: np.clip(poses[i], lower, upper) for i, t in enumerate(frames)}

    def scores(candidates) -> np.ndarray:
        """Each candidate's score: its surfaces posed and scored together, a frame at a
        time (in threads: the mesh likelihood's)."""
        unpacked = [unpack(np.asarray(x)) for x in candidates]
        total = np.array([-0.5 * float(shape[:n_shape] @ shape[:n_shape])
                          for shape, _ in unpacked])
        shapes = np.stack([shape for shape, _ in unpacked])
        for t in frames:
            total += likelihood.log_likelihood_of_shapes(
                shapes, np.stack([p[t] for _, p in unpacked]), observations[t])
        return total

    start = np.concatenate([beta[:n_shape]] + [states[t] for t in frames])
    steps = np.concatenate([np.full(n_shape, SHAPE_STEP)]
                           + [pose_steps(size)] * len(frames))
    unbounded = np.full(len(start), np.inf)  # the poses are clipped to their limits above
    best, before, after = refine_pose(scores, start, steps, -unbounded, unbounded,
                                      evaluations, seed + 1, POPULATION, strategy=CMA)
    if after <= before:
        return beta, dict(states), before, before
    shape, poses = unpack(best)
    return shape, poses, before, after


def pose_steps(size: int) -> np.ndarray:
    """CMA-ES's step of each DOF of a pose (root translation, root rotation, angles)."""
    out = np.full(size, POSE_STEPS[2])
    out[:3], out[3:6] = POSE_STEPS[0], POSE_STEPS[1]
    return out
