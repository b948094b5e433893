"""The needle-based body: each segment's surface is a field of needles around its bone.

A segment hangs from a joint; its axis leaves the joint towards the joint's
longest child (or along its own bone at the end of a chain). At S stations
along the axis (between the segment's ``start`` and ``end``, metres from the
joint) K needles leave the axis in a fan of directions θₖ = 2πk/K around it;
their tips, with a cap point on the axis at each end, make a watertight tube.
The tube is rigid with its joint, except near the ends, where its vertices
blend half-way into the parent's and the child's motion (so bent limbs don't
crack open at the joints).

Shape β, the low-dimensional view of the needles used by optimisation:

* ``J - 1`` log-scales of the bone lengths (every joint's offset from its parent;
  a segment's stations stretch with the bone along its axis);
* per segment, C = 4 control values of the log-radius ρ and of the log-ellipticity
  ε, spread along the bone and interpolated linearly to the stations: the needle
  rₛₖ = r⁰ₛₖ · exp(ρ(s)) · (e^{-ε} cos²θₖ + e^{ε} sin²θₖ)^{-1/2}, an ellipse of
  unchanged area stretched along θ = 0 for ε > 0.

β = 0 is the base needle field r⁰, e.g. fitted to a mesh by :func:`fit_needles`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from scipy.spatial import ConvexHull

from pfmocap.body.model import BodyModel, GaussianShapePrior
from pfmocap.body.skeleton import Skeleton
from pfmocap.body.skinning import joint_motions, skin_kernel
from pfmocap.errors import InputError
from pfmocap.geometry.raycast import first_hits

CONTROLS = 4  # control values of ρ and ε along each segment
BLEND = 0.3  # fraction of a bone's length over which its ends blend into the neighbours
PRIOR_SD = {"length": 0.08, "radius": 0.15, "ellipticity": 0.2}


@dataclass(frozen=True)
class Segment:
    """One tube: its ``joint``, rest ``axis`` and θ = 0 direction ``across`` (unit, world
    axes), extent ``start``…``end`` along the axis (metres from the joint), the joint
    whose bone it lies along (``bone``: the child it points to, or itself at a chain's end),
    and where each station's needles leave from: ``centres`` (S, 3), offsets ⟂ the axis
    from the axis point (the middle of the part's cross-section there)."""

    joint: int
    child: int  # the joint at the far end of the bone (-1 at a chain's end)
    axis: np.ndarray
    across: np.ndarray
    start: float
    end: float
    bone: int
    centres: np.ndarray

    def directions(self, k: int) -> np.ndarray:
        """The K needle directions (K, 3), counter-clockwise about the axis."""
        theta = 2 * np.pi * np.arange(k) / k
        side = np.cross(self.axis, self.across)
        return np.cos(theta)[:, None] * self.across + np.sin(theta)[:, None] * side


def standard_segments(skeleton: Skeleton, rest_joints: np.ndarray) -> list[tuple[int, int,
                                                                                  np.ndarray]]:
    """(joint, child, axis) for every joint: towards its farthest child, else along its bone."""
    out = []
    for j in range(skeleton.n_joints):
        children = np.flatnonzero(skeleton.parents == j)
        if len(children):
            lengths = np.linalg.norm(rest_joints[children] - rest_joints[j], axis=1)
            child = int(children[np.argmax(lengths)])
            axis = rest_joints[child] - rest_joints[j]
        else:
            child = -1
            axis = rest_joints[j] - rest_joints[skeleton.parents[j]]
        out.append((j, child, axis / np.linalg.norm(axis)))
    return out


def _across(axis: np.ndarray) -> np.ndarray:
    """θ = 0 of a segment: the body's left (+x) for vertical bones, else up (+z), made ⟂."""
    reference = np.array([1.0, 0, 0]) if abs(axis[2]) > 0.7 else np.array([0, 0, 1.0])
    across = reference - (reference @ axis) * axis
    return across / np.linalg.norm(across)


class NeedleBodyModel(BodyModel):
    """A needle field per segment on a skeleton (see the module's docstring)."""

    name = "needle"

    def __init__(self, skeleton: Skeleton, segments: list[Segment], needles: np.ndarray) -> None:
        needles = np.asarray(needles, dtype=np.float64)
        if needles.ndim != 3 or needles.shape[0] != len(segments):
            raise InputError(f"needles must be (segments, stations, directions) with "
                             f"{len(segments)} segments, got {needles.shape}")
        if not np.all(np.isfinite(needles)) or needles.min() <= 0:
            raise InputError("needle lengths must be positive and finite")
        self.skeleton = skeleton
        self.segments = list(segments)
        self.needles = needles
        self.n_stations, self.n_directions = needles.shape[1:]
        self._rest_joints = skeleton.joint_positions(skeleton.rest_state(1))[0]
        self._bone_lengths = np.linalg.norm(skeleton.offsets, axis=1)
        n_lengths = skeleton.n_joints - 1
        sd = np.concatenate([np.full(n_lengths, PRIOR_SD["length"]),
                             np.tile(np.r_[np.full(CONTROLS, PRIOR_SD["radius"]),
                                           np.full(CONTROLS, PRIOR_SD["ellipticity"])],
                                     len(segments))])
        self.shape_prior = GaussianShapePrior(np.zeros(sd.size), sd)
        self._last_shape: tuple[bytes, tuple] | None = None

    # shape parameters -------------------------------------------------------------------
    @property
    def n_shape(self) -> int:
        return self.skeleton.n_joints - 1 + 2 * CONTROLS * len(self.segments)

    def split_shape(self, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Length log-scales (J,) (0 for the root), and ρ, ε controls (segments, C)."""
        beta = self.check_shape(beta)
        n = self.skeleton.n_joints - 1
        scales = np.r_[0.0, beta[:n]]
        controls = beta[n:].reshape(len(self.segments), 2, CONTROLS)
        return scales, controls[:, 0], controls[:, 1]

    @property
    def stations(self) -> np.ndarray:
        """Relative position u ∈ [0, 1] of each station between a segment's start and end
        (the first and last rings lie at the ends, closed by flat caps)."""
        return np.linspace(0.0, 1.0, self.n_stations)

    def needle_lengths(self, beta: np.ndarray) -> np.ndarray:
        """Needle lengths (segments, S, K) of shape β."""
        _, rho, epsilon = self.split_shape(beta)
        u_controls = np.linspace(0.0, 1.0, CONTROLS)
        theta = 2 * np.pi * np.arange(self.n_directions) / self.n_directions
        r_scale = np.array([np.interp(self.stations, u_controls, c) for c in rho])
        e = np.array([np.interp(self.stations, u_controls, c) for c in epsilon])[..., None]
        ellipse = 1.0 / np.sqrt(np.exp(-e) * np.cos(theta) ** 2 + np.exp(e) * np.sin(theta) ** 2)
        return self.needles * np.exp(r_scale)[..., None] * ellipse

    def skeleton_for(self, beta: np.ndarray) -> Skeleton:
        scales, _, _ = self.split_shape(beta)
        return self.skeleton.with_offsets(self.skeleton.offsets * np.exp(scales)[:, None])

    def _axial_scale(self, scales: np.ndarray, segment: Segment) -> float:
        return float(np.exp(scales[segment.bone]))

    # surface ----------------------------------------------------------------------------
    @property
    def vertices_per_segment(self) -> int:
        return self.n_stations * self.n_directions + 2

    def rest_vertices(self, beta: np.ndarray) -> np.ndarray:
        """The unposed surface (V, 3): per segment, S rings of K needle tips, then the two
        cap points on the axis (start, end)."""
        scales, _, _ = self.split_shape(beta)
        joints = self.rest_joints(beta)
        lengths = self.needle_lengths(beta)
        blocks = []
        radial = np.exp(self.split_shape(beta)[1])  # centres move out with the radius
        u_controls = np.linspace(0.0, 1.0, CONTROLS)
        for segment, r, rho in zip(self.segments, lengths, radial, strict=True):
            scale = self._axial_scale(scales, segment)
            t = scale * (segment.start + self.stations * (segment.end - segment.start))
            widen = np.interp(self.stations, u_controls, rho)[:, None]
            centres = joints[segment.joint] + t[:, None] * segment.axis + widen * segment.centres
            tips = centres[:, None, :] + r[..., None] * segment.directions(self.n_directions)
            blocks += [tips.reshape(-1, 3), centres[[0, -1]]]
        return np.concatenate(blocks)

    def _axial_positions(self) -> np.ndarray:
        """Each rest vertex's position along its segment's axis, metres from the joint."""
        out = []
        for segment in self.segments:
            t = segment.start + self.stations * (segment.end - segment.start)
            out += [np.repeat(t, self.n_directions), [segment.start, segment.end]]
        return np.concatenate(out)

    def _build_faces(self) -> np.ndarray:
        s_count, k_count = self.n_stations, self.n_directions
        ring = np.arange(k_count)
        after = (ring + 1) % k_count
        faces = []
        for p in range(len(self.segments)):
            base = p * self.vertices_per_segment
            start_cap, end_cap = base + s_count * k_count, base + s_count * k_count + 1
            for s in range(s_count - 1):
                a, b = base + s * k_count + ring, base + s * k_count + after
                c, d = a + k_count, b + k_count
                faces += [np.stack([a, b, d], 1), np.stack([a, d, c], 1)]
            first, last = base + ring, base + (s_count - 1) * k_count + ring
            faces += [np.stack([np.full(k_count, start_cap), base + after, first], 1),
                      np.stack([np.full(k_count, end_cap), last, last - ring + after], 1)]
        return np.concatenate(faces).astype(np.int64)

    @cached_property
    def faces(self) -> np.ndarray:
        """Triangles (F, 3), made when first asked (the initialiser fits ~100 needle models
        a subject for their rings alone)."""
        return self._build_faces()

    @cached_property
    def _skin(self) -> tuple[np.ndarray, np.ndarray]:
        return self._build_skin()

    def _build_skin(self) -> tuple[np.ndarray, np.ndarray]:
        """Three slots a vertex: its joint, its parent (near the segment's start) and its
        child (near the end), each neighbour reaching half weight at the joint."""
        t = self._axial_positions()
        n = self.vertices_per_segment
        weights = np.zeros((t.size, 3))
        joints = np.zeros((t.size, 3), dtype=np.int64)
        for p, segment in enumerate(self.segments):
            block = slice(p * n, (p + 1) * n)
            parent = self.skeleton.parents[segment.joint]
            length = self._bone_lengths[segment.bone]
            width = BLEND * length
            joints[block] = (segment.joint, max(parent, 0), max(segment.child, 0))
            if parent >= 0:
                weights[block, 1] = 0.5 * np.clip(1 - t[block] / width, 0, 1)
            if segment.child >= 0:
                weights[block, 2] = 0.5 * np.clip(1 - (length - t[block]) / width, 0, 1)
            weights[block, 0] = 1 - weights[block, 1] - weights[block, 2]
        return weights, joints

    def _skin_inputs(self, beta: np.ndarray) -> tuple[Skeleton, np.ndarray, np.ndarray]:
        """The skeleton, rest joints and skin points of shape β (the last one is kept:
        tracking poses one shape many times)."""
        beta = self.check_shape(beta)
        key = beta.tobytes()
        if self._last_shape is None or self._last_shape[0] != key:
            points = np.repeat(self.rest_vertices(beta)[:, None, :], 3, axis=1)
            self._last_shape = (key, (self.skeleton_for(beta), self.rest_joints(beta),
                                      np.ascontiguousarray(points)))
        return self._last_shape[1]

    def vertices(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        skeleton, joints, points = self._skin_inputs(beta)
        rotation, translation = joint_motions(skeleton, joints, states)
        return skin_kernel(points, *self._skin, rotation, translation)

    # the low-dimensional views ----------------------------------------------------------
    def resampled(self, stations: int, directions: int) -> NeedleBodyModel:
        """The same needles at another resolution (linear along the bone, periodic around)."""
        u_old, u_new = self.stations, np.linspace(0.0, 1.0, stations)
        theta_old = 2 * np.pi * np.arange(self.n_directions) / self.n_directions
        theta_new = 2 * np.pi * np.arange(directions) / directions
        along = np.stack([[np.interp(u_new, u_old, column) for column in segment.T]
                          for segment in self.needles], axis=0).transpose(0, 2, 1)
        around = np.stack([[np.interp(theta_new, theta_old, row, period=2 * np.pi)
                            for row in segment] for segment in along])
        segments = [replace(s, centres=np.stack([np.interp(u_new, u_old, c)
                                                 for c in s.centres.T], axis=1))
                    for s in self.segments]
        return NeedleBodyModel(self.skeleton, segments, around)

    def tracking_proxy(self) -> NeedleBodyModel:
        """A coarser copy: the same stations (fewer cost far more agreement than fewer
        needles) with at most 12 needles a ring, lengthened so that each ring's polygon keeps
        the mean width of the full one's (288 triangles a segment at 12 stations)."""
        stations, directions = self.n_stations, min(12, self.n_directions)
        coarse = self.resampled(stations, directions)

        def width(k: int) -> float:  # mean width of a regular k-gon over that of its circle
            return k * np.sin(np.pi / k) / np.pi

        return NeedleBodyModel(self.skeleton, coarse.segments,
                               coarse.needles * width(self.n_directions) / width(directions))

    def ring_chain(self, beta: np.ndarray, stations: int = 5):
        """The needles' rings at ``stations`` stations a segment, for fast silhouettes."""
        from pfmocap.body.rings import rings_from_needles

        return rings_from_needles(self, beta, stations)

    def ellipses(self, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per station, the mean radius (segments, S) and the ellipticity log(a / b) of the
        best-fitting centred ellipse aligned with θ = 0 (segments, S)."""
        r = self.needle_lengths(beta)
        theta = 2 * np.pi * np.arange(self.n_directions) / self.n_directions
        # 1 / r² = (cos²θ) / a² + (sin²θ) / b², linear in 1/a² and 1/b²
        design = np.stack([np.cos(theta) ** 2, np.sin(theta) ** 2], axis=1)
        inverse, *_ = np.linalg.lstsq(design, (1.0 / r**2).reshape(-1, self.n_directions).T,
                                      rcond=None)
        a, b = 1 / np.sqrt(np.clip(inverse, 1e-12, None))
        shape = r.shape[:2]
        return r.mean(axis=2), np.log(a / b).reshape(shape)

    # measurements -----------------------------------------------------------------------
    def measurements(self, beta: np.ndarray) -> dict[str, float]:
        v = self.rest_vertices(beta)
        j = self.rest_joints(beta)
        name = self.skeleton.joint_index
        tips = v.reshape(len(self.segments), -1, 3)[:, :-2].reshape(
            len(self.segments), self.n_stations, self.n_directions, 3)

        def ring_girth(joints: tuple[str, ...], height: float) -> float:
            """The largest horizontal girth of these segments' rings nearest the height."""
            best = 0.0
            for p, segment in enumerate(self.segments):
                if self.skeleton.joint_names[segment.joint] in joints:
                    levels = tips[p, :, :, 2].mean(axis=1)
                    station = int(np.argmin(np.abs(levels - height)))
                    if abs(levels[station] - height) < 0.03:
                        best = max(best, float(ConvexHull(tips[p, station, :, :2]).area))
            return best

        def length(a: str, b: str) -> float:
            return float(0.5 * (np.linalg.norm(j[name("l_" + a)] - j[name("l_" + b)])
                                + np.linalg.norm(j[name("r_" + a)] - j[name("r_" + b)])))

        hip_z, knee_z = j[name("l_hip"), 2], j[name("l_knee"), 2]
        torso = ("pelvis", "spine", "thorax")
        return {
            "height": float(v[:, 2].max() - v[:, 2].min()),
            "thigh": length("hip", "knee"), "shin": length("knee", "ankle"),
            "upper_arm": length("shoulder", "elbow"), "forearm": length("elbow", "wrist"),
            "torso": float(np.linalg.norm(j[name("neck")] - j[name("pelvis")])),
            "chest_girth": ring_girth(torso, j[name("thorax"), 2]),
            "waist_girth": ring_girth(torso, j[name("spine"), 2]),
            "hip_girth": ring_girth(torso, hip_z),
            "thigh_girth": ring_girth(("l_hip",), hip_z - 0.25 * (hip_z - knee_z)),
        }


def nearest_segment_owners(vertices: np.ndarray, skeleton: Skeleton) -> np.ndarray:
    """The joint of each vertex: whose bone (joint → its farthest child) passes nearest."""
    joints = skeleton.joint_positions(skeleton.rest_state(1))[0]
    distances = []
    for j, child, axis in standard_segments(skeleton, joints):
        far = joints[child] if child >= 0 else joints[j] + 0.1 * axis
        length = np.linalg.norm(far - joints[j])
        t = np.clip((vertices - joints[j]) @ axis, 0.0, length)
        distances.append(np.linalg.norm(vertices - joints[j] - t[:, None] * axis, axis=1))
    return np.argmin(np.stack(distances, axis=1), axis=1)


def _slice_centres(across: np.ndarray, along: np.ndarray, t: np.ndarray,
                   axis: np.ndarray) -> np.ndarray:
    """The middle (S, 3) of the part's cross-section at each station: the centre of the
    bounding box, in the ring's plane, of the vertices within half a station spacing."""
    half = 0.5 * (t[1] - t[0]) if len(t) > 1 else np.inf
    near = np.abs(along[None, :] - t[:, None]) <= half  # (S, N): every station at once
    lowest = np.where(near[..., None], across[None], np.inf).min(axis=1)
    highest = np.where(near[..., None], across[None], -np.inf).max(axis=1)
    enough = near.sum(axis=1) >= 3
    centres = np.full((len(t), 3), np.nan)
    centres[enough] = 0.5 * (lowest[enough] + highest[enough])
    known = np.flatnonzero(np.isfinite(centres[:, 0]))
    for k in range(3):
        centres[:, k] = np.interp(t, t[known], centres[known, k])
    return centres - np.outer(centres @ axis, axis)


def outer_surface(faces: np.ndarray, fraction: float = 0.1) -> np.ndarray:
    """The faces of the mesh's large connected parts (at least ``fraction`` of the largest's
    faces): drops what lies inside a body, such as anny's eyes, teeth and tongue."""
    import trimesh

    adjacency = trimesh.graph.face_adjacency(faces)
    labels = trimesh.graph.connected_component_labels(adjacency, node_count=len(faces))
    counts = np.bincount(labels)
    return faces[counts[labels] >= fraction * counts.max()]


#: the outer surface and each joint's faces of the last few (faces, owners) seen: a body
#: model fits the needles of many shapes on one topology (the initialiser: ~100 a subject,
#: the topology's share 40 % of each fit)
_PARTS: dict[bytes, tuple[np.ndarray, dict[int, np.ndarray]]] = {}
_PARTS_KEPT = 4


def _surface_parts(faces: np.ndarray, owners: np.ndarray) -> tuple[np.ndarray,
                                                                   dict[int, np.ndarray]]:
    """(the outer surface's faces, each joint's faces among them: those touching a vertex
    it owns), kept for the last few topologies."""
    key = hashlib.blake2b(faces.tobytes() + b"|" + owners.tobytes(), digest_size=16).digest()
    if key not in _PARTS:
        outer = outer_surface(faces)
        joints = np.unique(owners)
        touching = owners[outer]  # (F, 3) the owner of each face's corners
        parts = {int(j): outer[(touching == j).any(axis=1)] for j in joints}
        if len(_PARTS) >= _PARTS_KEPT:
            _PARTS.pop(next(iter(_PARTS)))
        _PARTS[key] = (outer, parts)
    return _PARTS[key]


def _fill_misses(r: np.ndarray) -> np.ndarray:
    """Replace inf needles (S, K) by periodic interpolation around each ring; a ring that
    meets nothing closes the tube to a point if it is an end ring (the needles graze the
    tip of a head, a finger or a toe), and copies the nearest station otherwise."""
    r = r.copy()
    k = r.shape[1]
    theta = np.arange(k)
    for ring in r:
        hit = np.isfinite(ring)
        if hit.any() and not hit.all():
            ring[~hit] = np.interp(theta[~hit], theta[hit], ring[hit], period=k)
    good = np.flatnonzero(np.isfinite(r).all(axis=1))
    if len(good) == 0:
        return r
    for end in (0, len(r) - 1):
        if not np.isfinite(r[end]).any():
            r[end] = 1e-3
    for s in range(len(r)):
        if not np.isfinite(r[s]).all():
            r[s] = r[good[np.argmin(np.abs(good - s))]]
    return r


def fit_needles(mesh, skeleton: Skeleton, owners: np.ndarray | None = None,
                stations: int = 12, directions: int = 24) -> NeedleBodyModel:
    """A needle model of a mesh in the skeleton's rest pose, by casting the needles against
    it: each segment's needles go to the last triangle of its own part that they cross
    (the outer envelope: mouths and folds don't shorten them), its part being the faces
    touching the vertices ``owners`` assigns to its joint (by default the nearest bone's).

    ``mesh`` is a trimesh.Trimesh or a (vertices, faces) pair, in metres.
    """
    vertices, faces = (np.asarray(mesh.vertices), np.asarray(mesh.faces)) \
        if hasattr(mesh, "vertices") else (np.asarray(mesh[0]), np.asarray(mesh[1]))
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise InputError(f"fit_needles needs vertices (V, 3) and faces (F, 3), got "
                         f"{vertices.shape} and {faces.shape}")
    if owners is None:
        owners = nearest_segment_owners(vertices, skeleton)
    owners = np.asarray(owners)
    if owners.shape != (len(vertices),):
        raise InputError(f"owners must give one joint per vertex ({len(vertices)}), "
                         f"got shape {owners.shape}")
    joints = skeleton.joint_positions(skeleton.rest_state(1))[0]
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    _, faces_of = _surface_parts(faces, np.ascontiguousarray(owners, dtype=np.int64))
    segments, needles = [], []
    u = np.linspace(0.0, 1.0, stations)
    for j, child, axis in standard_segments(skeleton, joints):
        own = owners == j
        if own.sum() < 3:
            raise InputError(f"fit_needles: no surface belongs to joint "
                             f"{skeleton.joint_names[j]!r}")
        relative = vertices[own] - joints[j]
        along = relative @ axis
        start, end = float(along.min()), float(along.max())
        t = start + u * (end - start)
        segment = Segment(j, child, axis, _across(axis), start, end, child if child >= 0 else j,
                          _slice_centres(relative - along[:, None] * axis, along, t, axis))
        own_faces = faces_of[int(j)]
        origins = np.repeat(joints[j] + t[:, None] * axis + segment.centres, directions, axis=0)
        rays = np.tile(segment.directions(directions), (stations, 1))
        hits = first_hits(origins, rays, vertices, own_faces, last=True)
        r = _fill_misses(hits.reshape(stations, directions))
        if not np.isfinite(r).all():
            raise InputError(f"fit_needles: no needle of {skeleton.joint_names[j]!r} meets "
                             f"the mesh")
        segments.append(segment)
        needles.append(np.maximum(r, 1e-3))
    return NeedleBodyModel(skeleton, segments, np.array(needles))


__all__ = ["NeedleBodyModel", "Segment", "fit_needles"]
