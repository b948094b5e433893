"""The interface every body model shares: a skeleton dressed in a surface with shape parameters β.

    model.skeleton, model.n_shape, model.default_shape(), model.shape_prior
    model.rest_joints(beta)          (J, 3)
    model.vertices(beta, states)     (N, V, 3) posed surface, metres
    model.faces                      (F, 3)
    model.joints(beta, states)       (N, J, 3)
    model.measurements(beta)         height, segment lengths, girths
    model.export_mesh(beta, state, path)
    model.tracking_proxy()           a cheap surface with the same silhouettes
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pfmocap.body.skeleton import Skeleton
from pfmocap.errors import InputError
from pfmocap.files import atomic_output

MESH_FORMATS = (".obj", ".ply", ".glb")


@dataclass(frozen=True)
class GaussianShapePrior:
    """Independent Gaussians over β: N(mean, diag(sd²)); a standard normal for PCA betas."""

    mean: np.ndarray
    sd: np.ndarray

    def log_density(self, beta: np.ndarray) -> np.ndarray:
        """log p(β) for β (..., n_shape)."""
        z = (np.asarray(beta, dtype=np.float64) - self.mean) / self.sd
        return -0.5 * np.sum(z * z + np.log(2 * np.pi * self.sd**2), axis=-1)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n plausible shapes (n, n_shape)."""
        return self.mean + self.sd * rng.standard_normal((n, self.mean.size))


def ellipse_perimeter(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Perimeter of an ellipse with semi-axes a, b (Ramanujan's second approximation)."""
    h = ((a - b) / (a + b)) ** 2
    return np.pi * (a + b) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))


class SurfaceProxy(ABC):
    """A reduced surface of a body model: ``faces`` and ``vertices(beta, states)``."""

    faces: np.ndarray

    @abstractmethod
    def vertices(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Posed proxy surface (N, V', 3) for shape β and states (N, D)."""


class BodyModel(ABC):
    """A skeleton with a parameterised surface; subclasses define the surface."""

    name: str = ""
    skeleton: Skeleton
    shape_prior: GaussianShapePrior

    @property
    @abstractmethod
    def n_shape(self) -> int:
        """Number of shape parameters."""

    @property
    @abstractmethod
    def faces(self) -> np.ndarray:
        """Triangles (F, 3) of the surface, counter-clockwise seen from outside."""

    @abstractmethod
    def skeleton_for(self, beta: np.ndarray) -> Skeleton:
        """The skeleton with the bone lengths of shape β."""

    @abstractmethod
    def vertices(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Posed surface (N, V, 3) in metres for shape β and states (N, D)."""

    def vertices_of_shapes(self, betas: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Posed surfaces (N, V, 3), each of its own shape: βₙ (N, n_shape) in state
        xₙ (N, D)."""
        betas, states = np.atleast_2d(betas), np.atleast_2d(states)
        if len(betas) != len(states):
            raise InputError(f"{len(betas)} shapes for {len(states)} states")
        return np.stack([self.vertices(beta, state[None])[0]
                         for beta, state in zip(betas, states, strict=True)])

    def blend_shapes(self, betas: np.ndarray) -> tuple[np.ndarray, ...]:
        """What :meth:`pose_blends` poses, of shapes βₙ (N, n_shape), one row a shape (a
        slice of each poses a block of them): here the shapes themselves; a model whose
        rest surfaces are blended does that here, for all at once."""
        return (np.atleast_2d(np.asarray(betas, dtype=np.float64)),)

    def pose_blends(self, blends: tuple[np.ndarray, ...], states: np.ndarray) -> np.ndarray:
        """Posed surfaces (N, V, 3) of shapes from :meth:`blend_shapes`, in states (N, D)."""
        return self.vertices_of_shapes(blends[0], states)

    @abstractmethod
    def measurements(self, beta: np.ndarray) -> dict[str, float]:
        """Height, segment lengths and girths (metres) of shape β."""

    def default_shape(self) -> np.ndarray:
        """The mean subject's β."""
        return self.shape_prior.mean.copy()

    def check_shape(self, beta: np.ndarray) -> np.ndarray:
        """β as float64 (n_shape,), or a clear error."""
        beta = np.asarray(beta, dtype=np.float64)
        if beta.shape != (self.n_shape,):
            raise InputError(f"{self.name} shape parameters have shape ({self.n_shape},), "
                             f"got {beta.shape}")
        return beta

    def rest_joints(self, beta: np.ndarray) -> np.ndarray:
        """Joint positions (J, 3) of shape β in the rest pose."""
        skeleton = self.skeleton_for(self.check_shape(beta))
        return skeleton.joint_positions(skeleton.rest_state(1))[0]

    def joints(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Joint positions (N, J, 3) of shape β in states (N, D)."""
        return self.skeleton_for(self.check_shape(beta)).joint_positions(states)

    @abstractmethod
    def ring_chain(self, beta: np.ndarray):
        """The surface of shape β as a chain of convex rings along the skeleton's segments
        (:class:`pfmocap.body.rings.RingChain`), which the silhouette likelihood projects
        thousands of times a frame."""

    def tracking_proxy(self) -> BodyModel | SurfaceProxy:
        """A surface cheap enough to project thousands of times a frame, with ``faces`` and
        ``vertices(beta, states)``, whose silhouettes agree with this model's. Small models
        are their own proxy."""
        return self

    def export_mesh(self, beta: np.ndarray, state: np.ndarray, path: str | os.PathLike) -> Path:
        """Write the posed surface as OBJ, PLY or GLB (by suffix) via trimesh, atomically."""
        import trimesh

        path = Path(path)
        if path.suffix.lower() not in MESH_FORMATS:
            raise InputError(f"{path}: mesh format must be one of {', '.join(MESH_FORMATS)}")
        vertices = self.vertices(beta, np.atleast_2d(state))[0]
        mesh = trimesh.Trimesh(vertices=vertices, faces=self.faces, process=False)
        with atomic_output(path) as temporary:
            mesh.export(temporary, file_type=path.suffix.lower().lstrip("."))
        return path
