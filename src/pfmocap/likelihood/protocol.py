"""What every pose likelihood offers the tracker and the initialiser, and one way to make
any of them: :func:`Likelihood`.

A pose likelihood scores many states of one body (shape fixed) at once against one
frame's observation (:class:`pfmocap.vision.observation.Observation`):
``log_likelihood(states (N, D), observation) → (N,)``. The initialiser's mesh likelihood
(:mod:`pfmocap.likelihood.mesh`) scores shape and pose together and so takes the shape
too; it is not a pose likelihood.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Protocol

import numpy as np

from pfmocap.errors import InputError

#: the pyramid level the tracker compares silhouettes at (at the reference scale; each
#: camera adds its own extra levels, :func:`pfmocap.likelihood.silhouette_edge.extra_levels`)
TRACKING_LEVEL = 2
#: the coarsest pyramid level a likelihood may compare at (656 × 490 → 10 × 7 pixels;
#: beyond it a body is a pixel or two and every pose scores alike)
MAX_LEVEL = 6
KINDS = ("silhouette+edge", "bodytrack")


class PoseLikelihood(Protocol):
    """A batched log-likelihood of a body's poses (see the module's docstring)."""

    kind: str  #: what it compares ("silhouette+edge", "bodytrack", "…+keypoints")
    cameras: object  #: the :class:`~pfmocap.geometry.camera.CameraRig` it sees through
    skeleton: object  #: the :class:`~pfmocap.body.skeleton.Skeleton` of its shape

    @property
    def level(self) -> int:
        """The pyramid level it compares at (0: full resolution)."""

    def log_likelihood(self, states: np.ndarray, observation) -> np.ndarray:
        """log p(y | x) (N,) of states (N, D) given one frame's observation."""

    def at_level(self, level: int) -> PoseLikelihood:
        """The same likelihood at pyramid ``level`` (itself where it has one resolution)."""


def varying(likelihood, dofs: np.ndarray) -> AbstractContextManager:
    """A block of scores in which the poses differ from others scored in it in ``dofs``
    alone, for the likelihoods that draw the rest of the body once there (the
    silhouette+edge one: :mod:`pfmocap.likelihood.rests`); nothing for the others. The
    scores are the same either way."""
    block = getattr(likelihood, "varying", None)
    return nullcontext() if block is None else block(dofs)


def Likelihood(model, beta: np.ndarray, cameras, kind: str = "silhouette+edge",  # noqa: N802
               level: int = TRACKING_LEVEL, keypoints: bool = True,
               chain=None) -> PoseLikelihood:
    """The pose likelihood ``kind`` of ``model`` at shape ``beta`` seen by ``cameras``:
    "silhouette+edge" (pfmocap's, on the model's ring chain, or ``chain``; at pyramid
    ``level``) or "bodytrack" (PARSEC bodytrack's, on its primitive model; one
    resolution); with ``keypoints``, plus the 2D keypoints' term wherever an observation
    has keypoints (:mod:`pfmocap.likelihood.keypoints`)."""
    from pfmocap.likelihood.keypoints import WithKeypoints

    if kind == "silhouette+edge":
        from pfmocap.likelihood.silhouette_edge import (
            SilhouetteEdgeLikelihood,
            SilhouetteEdgeSettings,
        )

        image = SilhouetteEdgeLikelihood(model, beta, cameras,
                                         SilhouetteEdgeSettings(level=level), chain=chain)
    elif kind == "bodytrack":
        from pfmocap.likelihood.bodytrack import BodytrackLikelihood

        image = BodytrackLikelihood(model, beta, cameras)
    else:
        raise InputError(f"unknown likelihood {kind!r}; choose one of {', '.join(KINDS)}")
    return WithKeypoints(image) if keypoints else image


def tracking_likelihood(model, shape: np.ndarray, cameras, level: int = TRACKING_LEVEL,
                        chain=None, keypoints: bool = True) -> PoseLikelihood:
    """The silhouette+edge likelihood the tracker and the initialiser's refinements use,
    plus the 2D keypoints' term where an observation has keypoints (``keypoints``; off:
    silhouettes and edges alone)."""
    return Likelihood(model, shape, cameras, "silhouette+edge", level, keypoints, chain)
