"""Ring chains: each body segment as a few convex cross-section rings, for fast silhouettes.

A ring chain holds, for every pair of consecutive rings of a segment (a frustum),
the joint it is rigid with and the two rings' points (K of them each) in the
rest pose. Seen from a camera, a frustum's outline is the quadrilateral between
the rings' extreme points across the line of sight: with m the unit vector
perpendicular to the frustum's axis and to the ray to its middle, the corners
are cᵢ + min_k (pᵢₖ − cᵢ)·m · m and cᵢ + max_k (pᵢₖ − cᵢ)·m · m for both rings i —
the projection rule of bodytrack's cylinders, for convex rings of any shape.
Where two frusta meet, their outlines end on different chords of the rings there
(each frustum's m is its own), which leaves thin wedges uncovered across the
body. Each such pair is a *link*: where the two share their ring (within a
segment) both take its chord along the mean of their two m, so their outlines
meet edge to edge; where they do not (from one segment to the next), the
quadrilateral between the two chords (first's ring-1 low, second's ring-0 low,
its ring-0 high, first's ring-1 high) fills the gap. Filling those
quadrilaterals gives the body's silhouette with about 100 of them instead of
thousands of triangles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RingChain:
    """``joints`` (P,) and, in each joint's own frame, the ring points ``rings`` (P, 2, K, 3)
    and ring centres ``centres`` (P, 2, 3) of every frustum; ``links`` (L, 2): pairs of
    frusta (p, q) where p's ring 1 meets q's ring 0, whose outlines are joined."""

    joints: np.ndarray
    rings: np.ndarray
    centres: np.ndarray
    links: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    @property
    def n_frusta(self) -> int:
        return len(self.joints)

    def shared_links(self) -> np.ndarray:
        """Which links (L,) join frusta that share their ring: same joint, same points."""
        p, q = self.links[:, 0], self.links[:, 1]
        same = np.all(np.isclose(self.rings[p, 1], self.rings[q, 0], rtol=0.0, atol=1e-12),
                      axis=(1, 2)) & np.all(np.isclose(self.centres[p, 1], self.centres[q, 0],
                                                       rtol=0.0, atol=1e-12), axis=1)
        return (self.joints[p] == self.joints[q]) & same

    def posed(self, transforms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ring points (N, P, 2, K, 3) and centres (N, P, 2, 3) in the world for joint
        transforms (N, J, 4, 4): each frustum moves rigidly with its joint."""
        frames = transforms[:, self.joints]  # (N, P, 4, 4)
        R, t = frames[..., :3, :3], frames[..., :3, 3]
        points = np.einsum("npab,pikb->npika", R, self.rings) + t[:, :, None, None]
        centres = np.einsum("npab,pib->npia", R, self.centres) + t[:, :, None]
        return points, centres


def outline_quads(points: np.ndarray, centres: np.ndarray, eye: np.ndarray,
                  shared: np.ndarray | None = None) -> np.ndarray:
    """3D corners (P, 4, 3) of the frusta's outlines seen from ``eye`` (one posed body:
    points (P, 2, K, 3), centres (P, 2, 3)); corners in the order ring 0 low, ring 1 low,
    ring 1 high, ring 0 high. For each pair (p, q) in ``shared`` (S, 2), p's ring 1 being
    q's ring 0, both take that ring's chord along the mean of their m."""
    axis = centres[:, 1] - centres[:, 0]
    ray = 0.5 * (centres[:, 0] + centres[:, 1]) - eye
    m = np.cross(axis, ray)
    m /= np.linalg.norm(m, axis=1, keepdims=True)
    ends = np.stack([m, m], axis=1)  # (P, 2, 3): the direction at each ring
    if shared is not None and len(shared):
        p, q = np.asarray(shared, dtype=np.int64).T
        mean = m[p] + m[q]
        mean /= np.linalg.norm(mean, axis=1, keepdims=True)
        ends[p, 1], ends[q, 0] = mean, mean
    reach = np.einsum("pikc,pic->pik", points - centres[:, :, None], ends)
    low, high = reach.min(axis=2), reach.max(axis=2)  # (P, 2)
    return np.stack([centres[:, 0] + low[:, 0, None] * ends[:, 0],
                     centres[:, 1] + low[:, 1, None] * ends[:, 1],
                     centres[:, 1] + high[:, 1, None] * ends[:, 1],
                     centres[:, 0] + high[:, 0, None] * ends[:, 0]], axis=1)


def link_quads(corners: np.ndarray, links: np.ndarray) -> np.ndarray:
    """3D corners (L, 4, 3) of the quadrilaterals joining linked frusta's outlines
    (``corners``: :func:`outline_quads`'): between the first's ring-1 chord and the
    second's ring-0 chord. Where the chords cross it is not convex, and its two triangles
    (0, 1, 2) and (0, 2, 3) then cover the wedges on both sides."""
    links = np.asarray(links, dtype=np.int64).reshape(-1, 2)
    first, second = corners[links[:, 0]], corners[links[:, 1]]
    return np.stack([first[:, 1], second[:, 0], second[:, 3], first[:, 2]], axis=1)


def rings_from_needles(model, beta: np.ndarray,
                       stations: int | None = None) -> RingChain:
    """The rings of a needle body ``model`` (:class:`pfmocap.body.needle.NeedleBodyModel`)
    at every station, or ``stations`` evenly chosen ones a segment, as a ring chain."""
    n = model.n_stations
    chosen = np.arange(n) if stations is None else np.unique(
        np.round(np.linspace(0, n - 1, max(stations, 2))).astype(int))
    vertices = model.rest_vertices(beta).reshape(len(model.segments),
                                                 model.vertices_per_segment, 3)
    tips = vertices[:, :-2].reshape(len(model.segments), n, model.n_directions, 3)
    centres = tips.mean(axis=2)
    rest_joints = model.rest_joints(beta)  # the needle skeleton's rest frames are the world's
    joints, rings, middles, links = [], [], [], []
    first_frustum, last_frustum = {}, {}
    for p, segment in enumerate(model.segments):
        origin = rest_joints[segment.joint]
        first_frustum[segment.joint] = len(joints)
        for a, b in zip(chosen[:-1], chosen[1:], strict=True):
            if len(joints) > first_frustum[segment.joint]:  # the previous shares ring a
                links.append((len(joints) - 1, len(joints)))
            joints.append(segment.joint)
            rings.append(tips[p, [a, b]] - origin)
            middles.append(centres[p, [a, b]] - origin)
        last_frustum[segment.joint] = len(joints) - 1
    # and each segment's last frustum to the first of the segment its bone points to
    links += [(last_frustum[s.joint], first_frustum[s.child]) for s in model.segments
              if s.child >= 0 and s.child in first_frustum]
    return RingChain(np.array(joints), np.array(rings), np.array(middles),
                     np.array(links, dtype=np.int64).reshape(-1, 2))


class LinearRings:
    """A model's ring chain as a linear function of its first ``n_components`` shape
    coefficients about the shape ``about`` (default the mean, β = 0), ring points (in
    their joints' frames) r(β) = r(β₀) + Σₖ (βₖ − β₀ₖ) Δₖ, from one exact fit at β₀ and
    one a ``step`` along each component (Δₖ per unit) — for shape searches that try
    hundreds of shapes; the rest of β is β₀'s."""

    def __init__(self, model, n_components: int, about: np.ndarray | None = None,
                 step: float = 1.0) -> None:
        self.about = model.default_shape() if about is None else model.check_shape(about)
        base = model.ring_chain(self.about)
        self.n_components = int(n_components)
        self.joints, self.rings, self.centres = base.joints, base.rings, base.centres
        self.links = base.links
        self.ring_steps, self.centre_steps = [], []
        for k in range(self.n_components):
            beta = self.about.copy()
            beta[k] += step
            chain = model.ring_chain(beta)
            self.ring_steps.append((chain.rings - base.rings) / step)
            self.centre_steps.append((chain.centres - base.centres) / step)
        self.ring_steps, self.centre_steps = np.array(self.ring_steps), np.array(
            self.centre_steps)

    def at(self, beta: np.ndarray) -> RingChain:
        """The ring chain of shape β (its first ``n_components`` coefficients)."""
        b = np.asarray(beta, dtype=float)[:self.n_components] - self.about[:self.n_components]
        return RingChain(self.joints, self.rings + np.tensordot(b, self.ring_steps, axes=1),
                         self.centres + np.tensordot(b, self.centre_steps, axes=1), self.links)
