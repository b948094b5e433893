"""Ring chains: each body segment as a few convex cross-section rings, for fast silhouettes.

A ring chain holds, for every pair of consecutive rings of a segment (a frustum),
the joint it is rigid with and the two rings' points (K of them each) in the
rest pose. Seen from a camera, a frustum's outline is the quadrilateral between
the rings' extreme points across the line of sight: with m the unit vector
perpendicular to the frustum's axis and to the ray to its middle, the corners
are cᵢ + min_k (pᵢₖ − cᵢ)·m · m and cᵢ + max_k (pᵢₖ − cᵢ)·m · m for both rings i —
the projection rule of bodytrack's cylinders, for convex rings of any shape.
Filling those quadrilaterals gives the body's silhouette with about 60 of them
instead of thousands of triangles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfmocap.body.needle import NeedleBodyModel


@dataclass(frozen=True)
class RingChain:
    """``joints`` (P,) and, in each joint's own frame, the ring points ``rings`` (P, 2, K, 3)
    and ring centres ``centres`` (P, 2, 3) of every frustum."""

    joints: np.ndarray
    rings: np.ndarray
    centres: np.ndarray

    @property
    def n_frusta(self) -> int:
        return len(self.joints)

    def posed(self, transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ring points (N, P, 2, K, 3) and centres (N, P, 2, 3) in the world for joint
        transforms (N, J, 4, 4): each frustum moves rigidly with its joint."""
        frames = transforms[:, self.joints]  # (N, P, 4, 4)
        R, t = frames[..., :3, :3], frames[..., :3, 3]
        points = np.einsum("npab,pikb->npika", R, self.rings) + t[:, :, None, None]
        centres = np.einsum("npab,pib->npia", R, self.centres) + t[:, :, None]
        return points, centres


def outline_quads(points: np.ndarray, centres: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """3D corners (P, 4, 3) of the frusta's outlines seen from ``eye`` (one posed body:
    points (P, 2, K, 3), centres (P, 2, 3)); corners in the order ring 0 low, ring 1 low,
    ring 1 high, ring 0 high."""
    axis = centres[:, 1] - centres[:, 0]
    ray = 0.5 * (centres[:, 0] + centres[:, 1]) - eye
    m = np.cross(axis, ray)
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    reach = np.einsum("pikc,pc->pik", points - centres[:, :, None], m)
    low, high = reach.min(axis=2), reach.max(axis=2)  # (P, 2)
    return np.stack([centres[:, 0] + low[:, 0, None] * m, centres[:, 1] + low[:, 1, None] * m,
                     centres[:, 1] + high[:, 1, None] * m, centres[:, 0] + high[:, 0, None] * m],
                    axis=1)


def rings_from_needles(model: NeedleBodyModel, beta: np.ndarray,
                       stations: int | None = None) -> RingChain:
    """The needle model's own rings (every station, or ``stations`` evenly chosen ones a
    segment) as a ring chain."""
    n = model.n_stations
    chosen = np.arange(n) if stations is None else np.unique(
        np.round(np.linspace(0, n - 1, max(stations, 2))).astype(int))
    vertices = model.rest_vertices(beta).reshape(len(model.segments),
                                                 model.vertices_per_segment, 3)
    tips = vertices[:, :-2].reshape(len(model.segments), n, model.n_directions, 3)
    centres = tips.mean(axis=2)
    rest_joints = model.rest_joints(beta)  # the needle skeleton's rest frames are the world's
    joints, rings, middles = [], [], []
    for p, segment in enumerate(model.segments):
        origin = rest_joints[segment.joint]
        for a, b in zip(chosen[:-1], chosen[1:], strict=True):
            joints.append(segment.joint)
            rings.append(tips[p, [a, b]] - origin)
            middles.append(centres[p, [a, b]] - origin)
    return RingChain(np.array(joints), np.array(rings), np.array(middles))


class LinearRings:
    """A model's ring chain as a linear function of its first ``n_components`` shape
    coefficients, ring points (in their joints' frames) r(β) = r₀ + Σₖ βₖ Δₖ, from one
    exact fit at β = 0 and one a unit step along each component — for shape searches
    that try hundreds of shapes."""

    def __init__(self, model, n_components: int) -> None:
        zero = model.default_shape()
        base = model.ring_chain(zero)
        self.n_components = int(n_components)
        self.joints, self.rings, self.centres = base.joints, base.rings, base.centres
        self.ring_steps, self.centre_steps = [], []
        for k in range(self.n_components):
            beta = zero.copy()
            beta[k] += 1.0
            chain = model.ring_chain(beta)
            self.ring_steps.append(chain.rings - base.rings)
            self.centre_steps.append(chain.centres - base.centres)
        self.ring_steps, self.centre_steps = np.array(self.ring_steps), np.array(
            self.centre_steps)

    def at(self, beta: np.ndarray) -> RingChain:
        """The ring chain of shape β (its first ``n_components`` coefficients)."""
        b = np.asarray(beta, dtype=float)[:self.n_components]
        return RingChain(self.joints, self.rings + np.tensordot(b, self.ring_steps, axes=1),
                         self.centres + np.tensordot(b, self.centre_steps, axes=1))
