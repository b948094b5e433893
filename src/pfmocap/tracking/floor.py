"""The floor (z = 0): a standing body's lowest point touches it, no body point goes below.

Silhouettes hardly tell a body standing on the floor from one sunk into it and taller
(or on tiptoe and shorter): the masks' feet are a few pixels. Over the 14 synthetic
sessions of the benchmark the initialiser's first poses had their lowest point 14 mm
below the floor on average (01_01: 45 mm, its stature then 32 mm too tall), while the
truth's lowest point is on the floor (design notes). A Gaussian on the lowest point of
the body's ring chain (within a few mm of the mesh's) ties the pose to the floor.
"""

from __future__ import annotations

import numba
import numpy as np

FLOOR_SIGMA = 0.015  # m: the spread of a standing body's lowest point about the floor


class FloorContact:
    """Log-prior of poses on the floor, from the ring chain of one shape.

    ``standing``: the lowest point on the floor (a Gaussian of ``sigma`` both ways);
    otherwise only below the floor is penalised (feet may leave it)."""

    def __init__(self, chain, skeleton, sigma: float = FLOOR_SIGMA,
                 standing: bool = True) -> None:
        self.skeleton, self.sigma, self.standing = skeleton, sigma, standing
        self._joints = np.asarray(chain.joints)
        self._points = np.ascontiguousarray(
            np.asarray(chain.rings, dtype=float).reshape(len(self._joints), -1, 3))

    def lowest(self, states: np.ndarray, transforms: np.ndarray | None = None) -> np.ndarray:
        """Height (N,) of the lowest ring point of the posed body, states (N, D) (their
        joint transforms (N, J, 4, 4), if known)."""
        if transforms is None:
            transforms, _ = self.skeleton.forward_kinematics(np.atleast_2d(states))
        return _lowest(transforms, self._joints, self._points)

    def log_prior(self, states: np.ndarray, transforms: np.ndarray | None = None
                  ) -> np.ndarray:
        """log p(x) (N,) up to a constant, states (N, D) (their joint transforms, if
        known)."""
        z = self.lowest(states, transforms)
        if not self.standing:
            z = np.minimum(z, 0.0)
        return -0.5 * (z / self.sigma) ** 2


@numba.njit(cache=True)
def _lowest(transforms, joints, points):
    """min over frusta p and points k of z of transforms[n, joints[p]] · points[p, k]."""
    out = np.empty(transforms.shape[0])
    for n in range(transforms.shape[0]):
        low = np.inf
        for p in range(len(joints)):
            j = joints[p]
            a, b, c, d = (transforms[n, j, 2, 0], transforms[n, j, 2, 1],
                          transforms[n, j, 2, 2], transforms[n, j, 2, 3])
            for k in range(points.shape[1]):
                z = a * points[p, k, 0] + b * points[p, k, 1] + c * points[p, k, 2] + d
                if z < low:
                    low = z
        out[n] = low
    return out
