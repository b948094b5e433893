"""pfmocap's own likelihood: a bidirectional silhouette term and a chamfer edge term.

In each camera with a mask, at pyramid level L (pictures halved L times; a level at
the reference scale, to which each camera adds the halvings that bring its subject to
the size the humaneva4 rig's 656 × 490 cameras see, :func:`extra_levels`), the
model's silhouette S is rasterised from the body's ring chain (each segment as a
few convex cross-section rings, :mod:`pfmocap.body.rings`: about 84 outline
quadrilaterals, meeting edge to edge within a segment, and 16 more joining one
segment to the next, where the 2,988-triangle tracking proxy cost 25× more) and
compared with the observed mask M:

* outside = |S ∖ M| / |S|: the part of the model that falls outside the mask;
* uncovered = |M ∖ S| / |M|: the part of the mask the model leaves uncovered
  (what stops limbs collapsing into the torso);
* chamfer = mean over the model's contour pixels of min(d_E, cap) / cap, with d_E
  the distance to the nearest observed edge (Canny on the level's picture).

log p(y | x) = −λ Σ_cameras [w_s (outside + uncovered) + w_e chamfer]. A camera
without a mask in this frame contributes nothing. :func:`log_likelihood_reference`
is the plain version (rasterising with
:func:`pfmocap.vision.raster.rasterise_quads_numpy`: a convex quadrilateral covers the
pixel centres inside or on its edges, any other those of its two triangles);
:class:`SilhouetteEdgeLikelihood` runs one numba pass per particle and camera, filling
the same pixels a span a row into bit-packed rows (:mod:`pfmocap.vision.bits`) over the
silhouette's bounding box, then counting area, coverage and contour 64 pixels at a time.
Poses alike but in one part (a limb searched, partitioned sampling's arm and leg stages)
draw what they share once and their moving frusta on a copy of it
(:mod:`pfmocap.likelihood.rests`; :meth:`SilhouetteEdgeLikelihood.varying`): the same
scores.
"""

from __future__ import annotations

import copy
import functools
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace

import cv2
import numba
import numpy as np

from pfmocap.body.rings import link_quads, outline_quads
from pfmocap.errors import InputError
from pfmocap.geometry.camera import CameraRig, camera_scalars, pixel_of
from pfmocap.likelihood.rests import MovingPart, Rests, moving_part
from pfmocap.vision.bits import pack_rows, popcount, trailing_zeros
from pfmocap.vision.edges import canny_edges, distance_to, mask_boundary, mask_pyramid
from pfmocap.vision.observation import Observation
from pfmocap.vision.raster import fill_quad_bits, rasterise_quads_numpy

#: particles from which the scores are shared between threads: two threads score even
#: two poses in 0.11 ms against one's 0.15 (01_01, level 1)
PARALLEL_FROM = 2
#: poses in a batch from which the part of the body they have alike is drawn once
#: (:mod:`pfmocap.likelihood.rests`)
STILL_FROM = 4


#: the scale every tuned level assumes, pixels a metre where the cameras look: the
#: benchmark's humaneva4 sessions of motions in place, zoomed in to fit the motion, have
#: 179–228 (5 clips, geometric mean 200; the walks' wider rigs 39–48 px)
REFERENCE_PIXELS_PER_METRE = 200.0
#: where the cameras' axes meet nowhere, their depth to the subject is taken as humaneva4's
REFERENCE_DEPTH = float(np.hypot(4.0, 1.0))
#: the least eigenvalue of Σ (I − a aᵀ) over the optical axes a under which the axes are
#: taken as parallel (no point they meet near): two axes 12° apart
PARALLEL_AXES = 0.02


def axes_meeting_point(cameras) -> np.ndarray | None:
    """The point nearest all the cameras' optical axes (least squares: where they look),
    or None where the axes are near parallel or it lies behind a camera."""
    normal, right = np.zeros((3, 3)), np.zeros(3)
    for camera in cameras:
        across = np.eye(3) - np.outer(camera.R[2], camera.R[2])
        normal += across
        right += across @ camera.centre
    if len(cameras) < 2 or np.linalg.eigvalsh(normal)[0] < PARALLEL_AXES:
        return None
    point = np.linalg.solve(normal, right)
    if any((camera.R @ point + camera.t)[2] <= 0 for camera in cameras):
        return None
    return point


def pixels_per_metre(cameras, point: np.ndarray | None = None) -> np.ndarray:
    """Each camera's (C,) pixels a metre at ``point`` (default :func:`axes_meeting_point`;
    where there is none, at the reference rig's distance): its focal length (the mean of
    fx and fy) over the point's depth."""
    point = axes_meeting_point(cameras) if point is None else np.asarray(point, dtype=float)
    return np.array([0.5 * (camera.K[0, 0] + camera.K[1, 1])
                     / (REFERENCE_DEPTH if point is None else (camera.R @ point + camera.t)[2])
                     for camera in cameras])


def extra_levels(cameras, point: np.ndarray | None = None) -> tuple[int, ...]:
    """The halvings each camera adds to every pyramid level, so that a subject at ``point``
    (see :func:`pixels_per_metre`) spans about as many level pixels as on the reference
    rig: log2 of its pixels a metre over REFERENCE_PIXELS_PER_METRE, rounded, never
    negative (0 on the benchmark's sessions, 1 on the Pose2Sim demo's 1080 × 1920 phones
    3.3–3.8 m away: 445–506 px a metre)."""
    ratio = pixels_per_metre(cameras, point) / REFERENCE_PIXELS_PER_METRE
    return tuple(max(0, int(np.round(np.log2(r)))) for r in ratio)


@dataclass(frozen=True)
class SilhouetteEdgeSettings:
    """The silhouette+edge likelihood's comparison (the module's docstring has the terms):
    where, how each term weighs, and how sharply the score falls off."""

    #: pyramid level of the comparison at the reference scale (656 × 490 → 82 × 62)
    level: int = 3
    silhouette_weight: float = 1.0  # weight of the silhouette mismatch term
    edge_weight: float = 0.5  # weight of the edge (chamfer) term
    edge_cap_px: float = 4.0  # chamfer distances saturate here (level pixels)
    sharpness: float = 20.0  # λ
    #: halvings each camera adds to ``level`` (:func:`extra_levels`); None: none where the
    #: settings are used alone, the cameras' own in :class:`SilhouetteEdgeLikelihood`
    extra_levels: tuple[int, ...] | None = None

    def camera_levels(self, n_cameras: int) -> tuple[int, ...]:
        """Each camera's own pyramid level: ``level`` plus its extra halvings."""
        extra = (0,) * n_cameras if self.extra_levels is None else self.extra_levels
        if len(extra) != n_cameras:
            raise InputError(f"the likelihood has extra pyramid levels for {len(extra)} "
                             f"cameras, the observation {n_cameras} cameras")
        return tuple(self.level + int(e) for e in extra)


def level_pixels(pixels: np.ndarray, level: int) -> np.ndarray:
    """Full-resolution pixel coordinates → those of pyramid level ``level`` (pixel centres
    at integers on both: u_L = (u + 0.5) / 2^L − 0.5)."""
    scale = 2.0 ** level
    return (pixels + 0.5) / scale - 0.5


@dataclass
class LevelMaps:
    """One frame at the comparison level: masks (C, h, w) uint8 (0 where none), mask areas
    (C,), edge distances (C, h, w) float32, which cameras have a mask (C,) bool, the masks
    bit-packed (C, h, words) uint64 (:mod:`pfmocap.vision.bits`) and each camera's own
    picture size (C, 2) [width, height]: cameras of different sizes share arrays of the
    largest, padded with no mask and the capped edge distance beyond their own."""

    masks: np.ndarray
    areas: np.ndarray
    edge_distance: np.ndarray
    has_mask: np.ndarray
    mask_bits: np.ndarray
    sizes: np.ndarray

    def mask(self, camera: int) -> np.ndarray:
        """Camera ``camera``'s mask at its own size."""
        width, height = self.sizes[camera]
        return self.masks[camera, :height, :width]

    def distance(self, camera: int) -> np.ndarray:
        """Camera ``camera``'s edge distances at its own size."""
        width, height = self.sizes[camera]
        return self.edge_distance[camera, :height, :width]


def _padded(pictures: list[np.ndarray], fill, dtype) -> np.ndarray:
    """Pictures of different sizes in one (C, H, W) array of the largest, ``fill`` beyond."""
    height = max(p.shape[0] for p in pictures)
    width = max(p.shape[1] for p in pictures)
    out = np.full((len(pictures), height, width), fill, dtype=dtype)
    for c, picture in enumerate(pictures):
        out[c, :picture.shape[0], :picture.shape[1]] = picture
    return out


def _picture(observation: Observation, camera: int, level: int) -> np.ndarray:
    """The camera's grey picture at pyramid ``level`` (cv2.pyrDown of the level above; kept
    in the observation, so that every level shares the halvings)."""
    if level == 0:
        return observation.images[camera]
    return observation.derived(f"grey level {level}", camera,
                               lambda: cv2.pyrDown(_picture(observation, camera, level - 1)))


def mask_at_level(observation: Observation, camera: int, level: int) -> np.ndarray:
    """The camera's mask at pyramid ``level`` (as :func:`pfmocap.vision.edges.mask_pyramid`,
    kept in the observation)."""
    if level == 0:
        return np.asarray(observation.masks[camera], dtype=bool)
    return observation.derived(f"mask level {level}", camera,
                               lambda: mask_pyramid(
                                   mask_at_level(observation, camera, level - 1), 2)[-1])


def _edge_distance(observation: Observation, camera: int, level: int) -> np.ndarray:
    """Distances (float32) to Canny's edges of the camera's picture at ``level``."""
    return observation.derived(
        f"edge distance level {level}", camera,
        lambda: distance_to(canny_edges(_picture(observation, camera, level), blur_sigma=0.0)))


def level_maps(observation: Observation, settings: SilhouetteEdgeSettings) -> LevelMaps:
    """The frame's maps at each camera's level (:meth:`SilhouetteEdgeSettings.camera_levels`),
    computed once per observation."""
    levels = settings.camera_levels(observation.n_cameras)

    def compute() -> LevelMaps:
        masks, distances, has = [], [], []
        for camera, level in enumerate(levels):
            distance = _edge_distance(observation, camera, level)
            distances.append(distance)
            if observation.masks[camera] is None:
                masks.append(np.zeros(distance.shape, np.uint8))
                has.append(False)
            else:
                level_mask = mask_at_level(observation, camera, level)
                if level_mask.shape != distance.shape:
                    level_mask = cv2.resize(level_mask.astype(np.uint8), distance.shape[::-1],
                                            interpolation=cv2.INTER_NEAREST) > 0
                masks.append(level_mask.astype(np.uint8))
                has.append(bool(level_mask.any()))
        sizes = np.array([[m.shape[1], m.shape[0]] for m in masks], dtype=np.int64)
        masks = _padded(masks, 0, np.uint8)
        return LevelMaps(masks, masks.reshape(len(masks), -1).sum(axis=1).astype(np.float64),
                         _padded(distances, np.float32(1e6), np.float32), np.array(has),
                         pack_rows(masks), sizes)

    return observation.derived(f"silhouette+edge levels {levels}", -1, compute)


def camera_errors(silhouette: np.ndarray, mask: np.ndarray, edge_distance: np.ndarray,
                  settings: SilhouetteEdgeSettings) -> tuple[float, float, float]:
    """(outside, uncovered, chamfer) of a model silhouette against a mask (plain numpy)."""
    area = silhouette.sum()
    mask = mask.astype(bool)
    outside = (silhouette & ~mask).sum() / area if area else 1.0
    uncovered = (mask & ~silhouette).sum() / mask.sum() if mask.any() else 0.0
    contour = mask_boundary(silhouette)
    chamfer = (np.minimum(edge_distance[contour].astype(np.float64), settings.edge_cap_px).mean()
               / settings.edge_cap_px) if contour.any() else 1.0
    return float(outside), float(uncovered), float(chamfer)


def silhouette_quads(chain, transforms: np.ndarray, camera) -> np.ndarray:
    """Level-0 pixels ((P + L)·4, 2) of the outline quadrilaterals of one posed body (its
    shared rings' chords in common), then those joining its other links."""
    points, centres = chain.posed(transforms[None])
    shared = chain.shared_links()
    corners = outline_quads(points[0], centres[0], camera.centre, chain.links[shared])
    corners = np.concatenate([corners, link_quads(corners, chain.links[~shared])])
    return camera.project(corners.reshape(-1, 3))


def log_likelihood_reference(model, beta: np.ndarray, cameras: CameraRig, maps: LevelMaps,
                             state: np.ndarray, settings: SilhouetteEdgeSettings) -> float:
    """The plain, readable silhouette+edge likelihood of one state."""
    chain = model.ring_chain(beta)
    transforms, _ = model.skeleton_for(beta).forward_kinematics(np.atleast_2d(state))
    levels = settings.camera_levels(len(cameras))
    total = 0.0
    for c, camera in enumerate(cameras):
        if not maps.has_mask[c]:
            continue
        w, h = maps.sizes[c]
        pixels = level_pixels(silhouette_quads(chain, transforms[0], camera), levels[c])
        silhouette = rasterise_quads_numpy(pixels.reshape(-1, 4, 2), (w, h))
        outside, uncovered, chamfer = camera_errors(silhouette, maps.mask(c),
                                                    maps.distance(c), settings)
        total += (settings.silhouette_weight * (outside + uncovered)
                  + settings.edge_weight * chamfer)
    return -settings.sharpness * total


#: the kernel's scratch holds one column per frustum; its shape is a compile-time constant,
#: so that LLVM sees constant row strides, proves the rows apart and vectorises the loops
#: over frusta (outlines and projections: 4 at a time). 136 columns, not 128: rows
#: 1,088 bytes apart do not all fall into the same cache sets
MAX_FRUSTA, MAX_RING_POINTS = 136, 24
#: scratch rows: the ring centres in the world, the outline's direction m at each ring
#: (the frustum's own, or at a shared ring the mean of both frusta's), each ring's lowest
#: and highest reach along it, then the four corners' level pixels (x, y) and each
#: frustum's pixel bounding box; the ring points (ring i, point k, axis a) in the world
#: have a scratch of their own, which LLVM checks against this one once per loop
_CENTRES = 0
_DIRECTION = _CENTRES + 6
_LOW, _HIGH = _DIRECTION + 6, _DIRECTION + 8
_PIXELS = _HIGH + 2
_BOX = _PIXELS + 8
_ROWS = _BOX + 4
#: where the rest ring centres follow the rest ring points in the kernel's scratch
_RING_CENTRES = 2 * MAX_RING_POINTS * 3


@numba.njit(cache=True, inline="always", error_model="numpy")
def _level_pixel(camera, x, y, z):
    """A world point to pixels of the pyramid level (``camera``:
    :func:`pfmocap.geometry.camera.camera_scalars`, its scale the level's; NaN at or
    behind the camera), without branches: the loop over frusta vectorises."""
    u, v, depth = pixel_of(camera, x, y, z)
    scale = camera[25]
    behind = depth <= 1e-9
    return (np.nan if behind else (u + 0.5) / scale - 0.5,
            np.nan if behind else (v + 0.5) / scale - 0.5)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _or(value, default):
    """``value``, or ``default`` where it is NaN."""
    return value if value == value else default


@numba.njit(cache=True, inline="always", error_model="numpy")
def _reach_extremes(S, points, n_drawn, n_points, i):
    """The first ``n_drawn`` frusta's lowest and highest reach of ring ``i`` along the
    outline's direction there (``i`` a constant where inlined: the rows are then too, and
    the loop vectorises — it does not from a frustum other than the first)."""
    C, M = _CENTRES + 3 * i, _DIRECTION + 3 * i
    for p in range(n_drawn):
        S[_LOW + i, p], S[_HIGH + i, p] = np.inf, -np.inf
    for k in range(n_points):
        row = (i * MAX_RING_POINTS + k) * 3
        for p in range(n_drawn):
            reach = ((points[row, p] - S[C, p]) * S[M, p]
                     + (points[row + 1, p] - S[C + 1, p]) * S[M + 1, p]
                     + (points[row + 2, p] - S[C + 2, p]) * S[M + 2, p])
            S[_LOW + i, p] = min(S[_LOW + i, p], reach)
            S[_HIGH + i, p] = max(S[_HIGH + i, p], reach)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _corner_pixel(S, camera, p, i, reach, mx, my, mz):
    """Pixels of the point ``reach`` along m from frustum p's ring centre ``i``."""
    C = _CENTRES + 3 * i
    return _level_pixel(camera, S[C, p] + reach * mx, S[C + 1, p] + reach * my,
                        S[C + 2, p] + reach * mz)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _outline_pixels(S, points, n_frusta, n_drawn, n_points, shared, K, dist, R, t, eye,
                    scale):
    """The first ``n_drawn`` frusta's outline quadrilaterals seen from ``eye`` (as
    :func:`pfmocap.body.rings.outline_quads`, the pairs ``shared`` taking their ring's
    chord along the mean of their directions: the directions of the first ``n_frusta``
    are found, the drawn and those sharing their rings, and the pairs of a drawn one
    averaged), projected: S's pixel and box rows."""
    C = _CENTRES
    camera = camera_scalars(K, dist, R, t, scale)
    ex, ey, ez = eye[0], eye[1], eye[2]  # scalars: the loops then read S and points alone
    for p in range(n_frusta):
        ax, ay, az = S[C + 3, p] - S[C, p], S[C + 4, p] - S[C + 1, p], S[C + 5, p] - S[C + 2, p]
        rx = 0.5 * (S[C, p] + S[C + 3, p]) - ex
        ry = 0.5 * (S[C + 1, p] + S[C + 4, p]) - ey
        rz = 0.5 * (S[C + 2, p] + S[C + 5, p]) - ez
        mx, my, mz = ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx
        norm = np.sqrt(mx * mx + my * my + mz * mz)
        mx, my, mz = mx / norm, my / norm, mz / norm
        S[_DIRECTION, p], S[_DIRECTION + 1, p], S[_DIRECTION + 2, p] = mx, my, mz
        S[_DIRECTION + 3, p], S[_DIRECTION + 4, p], S[_DIRECTION + 5, p] = mx, my, mz
    for k in range(shared.shape[0]):  # p's ring 1 is q's ring 0 (p's ring-1 slot and q's
        p, q = shared[k, 0], shared[k, 1]  # ring-0 slot are set by this pair alone)
        if p >= n_drawn and q >= n_drawn:
            continue
        mx = S[_DIRECTION + 3, p] + S[_DIRECTION, q]
        my = S[_DIRECTION + 4, p] + S[_DIRECTION + 1, q]
        mz = S[_DIRECTION + 5, p] + S[_DIRECTION + 2, q]
        norm = np.sqrt(mx * mx + my * my + mz * mz)
        mx, my, mz = mx / norm, my / norm, mz / norm
        S[_DIRECTION + 3, p], S[_DIRECTION + 4, p], S[_DIRECTION + 5, p] = mx, my, mz
        S[_DIRECTION, q], S[_DIRECTION + 1, q], S[_DIRECTION + 2, q] = mx, my, mz
    _reach_extremes(S, points, n_drawn, n_points, 0)
    _reach_extremes(S, points, n_drawn, n_points, 1)
    M = _DIRECTION
    for p in range(n_drawn):
        # ring 0 low, ring 1 low, ring 1 high, ring 0 high
        x0, y0 = _corner_pixel(S, camera, p, 0, S[_LOW, p], S[M, p], S[M + 1, p], S[M + 2, p])
        x1, y1 = _corner_pixel(S, camera, p, 1, S[_LOW + 1, p], S[M + 3, p], S[M + 4, p],
                               S[M + 5, p])
        x2, y2 = _corner_pixel(S, camera, p, 1, S[_HIGH + 1, p], S[M + 3, p], S[M + 4, p],
                               S[M + 5, p])
        x3, y3 = _corner_pixel(S, camera, p, 0, S[_HIGH, p], S[M, p], S[M + 1, p],
                               S[M + 2, p])
        P = _PIXELS
        S[P, p], S[P + 1, p], S[P + 2, p], S[P + 3, p] = x0, y0, x1, y1
        S[P + 4, p], S[P + 5, p], S[P + 6, p], S[P + 7, p] = x2, y2, x3, y3
        left = min(min(_or(x0, np.inf), _or(x1, np.inf)), min(_or(x2, np.inf), _or(x3, np.inf)))
        right = max(max(_or(x0, -np.inf), _or(x1, -np.inf)),
                    max(_or(x2, -np.inf), _or(x3, -np.inf)))
        top = min(min(_or(y0, np.inf), _or(y1, np.inf)), min(_or(y2, np.inf), _or(y3, np.inf)))
        bottom = max(max(_or(y0, -np.inf), _or(y1, -np.inf)),
                     max(_or(y2, -np.inf), _or(y3, -np.inf)))
        S[_BOX, p], S[_BOX + 1, p], S[_BOX + 2, p], S[_BOX + 3, p] = left, right, top, bottom


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rest_columns(rings, centres):
    """The rest ring points and centres (P, 2, K, 3), (P, 2, 3) with one column a frustum,
    as the kernel's scratch holds the posed ones: the loop posing them then runs over
    frusta, which vectorises (4.4 → 2.2 µs a pose)."""
    rest = np.empty((2 * MAX_RING_POINTS * 3 + 6, MAX_FRUSTA))
    for p in range(rings.shape[0]):
        for i in range(2):
            for k in range(rings.shape[2]):
                for a in range(3):
                    rest[(i * MAX_RING_POINTS + k) * 3 + a, p] = rings[p, i, k, a]
            for a in range(3):
                rest[_RING_CENTRES + 3 * i + a, p] = centres[p, i, a]
    return rest


@numba.njit(cache=True, inline="always", error_model="numpy")
def _pose_rings(transforms, ring_joints, rest, frames, points, S, n_drawn, n_posed,
                n_points):
    """One pose's ring points of the first ``n_drawn`` frusta (into ``points``) and
    centres of the first ``n_posed`` (into S's centre rows) in the world, from its joint
    ``transforms`` (J, 4, 4): each frustum's joint frame copied into a column of
    ``frames``, then every point posed in a loop over frusta."""
    for p in range(n_posed):
        f = transforms[ring_joints[p]]
        for a in range(3):
            for b in range(4):
                frames[4 * a + b, p] = f[a, b]
    for i in range(2):
        for k in range(n_points + 1):
            row = (i * MAX_RING_POINTS + k) * 3 if k < n_points else _RING_CENTRES + 3 * i
            n = n_drawn if k < n_points else n_posed
            for a in range(3):
                target = row + a if k < n_points else _CENTRES + 3 * i + a
                for p in range(n):
                    v = (frames[4 * a, p] * rest[row, p] + frames[4 * a + 1, p]
                         * rest[row + 1, p] + frames[4 * a + 2, p] * rest[row + 2, p]
                         + frames[4 * a + 3, p])
                    if k < n_points:
                        points[target, p] = v
                    else:
                        S[target, p] = v


@numba.njit(cache=True, error_model="numpy")
def _count_pixels(rows, mask, distance, y0, y1, k0, k1, cap):
    """(area, covered, contour, chamfer) of the silhouette in bit-packed ``rows`` (pixel
    row y at rows[y + 1], zero rows above and below) over rows y0 … y1 and words k0 … k1:
    its pixels, those on the packed ``mask``, those with a neighbour off the silhouette
    (the contour; the picture's border counts as off) and their capped edge distances'
    sum — a word of 64 pixels at a time, the contour's pixels one by one."""
    area, covered, contour, chamfer = 0, 0, 0, 0.0
    for y in range(y0, y1 + 1):
        for k in range(k0, k1 + 1):
            word = rows[y + 1, k]
            if word == 0:
                continue
            left = (word << np.uint64(1)) | (rows[y + 1, k - 1] >> np.uint64(63))
            right = (word >> np.uint64(1)) | (rows[y + 1, k + 1] << np.uint64(63))
            edge = word & ~(left & right & rows[y, k] & rows[y + 2, k])
            area += popcount(word)
            covered += popcount(word & mask[y, k])
            contour += popcount(edge)
            first = (k - 1) * 64
            while edge:
                chamfer += min(distance[y, first + trailing_zeros(edge)], cap)
                edge &= edge - np.uint64(1)
    return area, covered, contour, chamfer


#: the kernel's modes: score every pose on its own; score poses on rests drawn before
#: (the body but its first frusta and the links that touch them); draw the poses' rests
_ALONE, _ON_STILL, _DRAW_STILL = 0, 1, 2


@numba.njit(cache=True, inline="always", error_model="numpy")
def _window(left, right, top, bottom, width, height):
    """The pixel box (x0, x1, y0, y1) of a silhouette's corners' extremes, in the picture
    (empty where x1 < x0 or y1 < y0)."""
    x0, y0, x1, y1 = width, height, -1, -1
    if right >= left:  # some corner in front of the camera
        # clamped first: a corner near the camera's plane projects anywhere
        x0 = int(np.ceil(min(max(left, -1.0), width)))
        x1 = int(np.floor(max(min(right, width), -1.0)))
        y0 = int(np.ceil(min(max(top, -1.0), height)))
        y1 = int(np.floor(max(min(bottom, height), -1.0)))
    return max(x0, 0), min(x1, width - 1), max(y0, 0), min(y1, height - 1)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _fill_quads(rows, S, quads, n_frusta, links, x0, x1, y0, y1):
    """The ``quads`` into ``rows`` within the box: k < n_frusta frustum k's quadrilateral
    (its corners 0 1 2 3), otherwise link k − n_frusta's, between p's ring-1 chord and q's
    ring-0 chord (p's 1, q's 0, q's 3, p's 2): one loop, so that the filler is inlined (and
    compiled) once."""
    P = _PIXELS
    for j in range(quads.shape[0]):
        k = quads[j]
        if k < n_frusta:
            p = q = k
            i0, i1, i2, i3 = P, P + 2, P + 4, P + 6
        else:
            p, q = links[k - n_frusta, 0], links[k - n_frusta, 1]
            i0, i1, i2, i3 = P + 2, P, P + 6, P + 4
        fill_quad_bits(rows, S[i0, p], S[i0 + 1, p], S[i1, q], S[i1 + 1, q], S[i2, q],
                       S[i2 + 1, q], S[i3, p], S[i3 + 1, p], x0, x1, y0, y1)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _silhouette_edge_kernel(transforms, ring_joints, rings, centres, shared, links, Ks, dists,
                            Rs, ts, eyes, scales, mask_bits, sizes, areas, edge_distance,
                            has_mask, silhouette_weight, edge_weight, cap, sharpness, n_drawn,
                            n_directed, quads, still, still_boxes, still_of, mode, out, first=0,
                            last=-1):
    """Scores of particles first … last − 1 (all by default) into ``out``; ``shared`` (S, 2)
    and ``links`` (L, 2): the ring chain's links whose frusta share their ring (one chord)
    and the others (a quadrilateral between); ``scales`` (C,): 2 to the power of each
    camera's level; ``sizes`` (C, 2): each camera's own width and height (the maps are
    padded to the largest). Each pose draws the first ``n_drawn`` frusta's outlines (the
    first ``n_directed`` posed: those and the frusta sharing their rings) and the
    ``quads`` (see :func:`_fill_quads`); ``mode`` (``_ALONE``, ``_ON_STILL``,
    ``_DRAW_STILL``) says on what: nothing; or its rest, ``still[still_of[n]]`` (C, rows,
    words) with its boxes ``still_boxes[still_of[n]]`` (C, 4); or into that rest itself
    (given zeros), which is then all it does."""
    n_cameras, max_height = edge_distance.shape[0], edge_distance.shape[1]
    n_frusta, n_points = rings.shape[0], rings.shape[2]
    S = np.empty((_ROWS, MAX_FRUSTA))
    points = np.empty((2 * MAX_RING_POINTS * 3, MAX_FRUSTA))
    rest = _rest_columns(rings, centres)
    frames = np.empty((12, MAX_FRUSTA))
    rows = np.zeros((max_height + 2, mask_bits.shape[2]), dtype=np.uint64)  # zero rows round
    last = transforms.shape[0] if last < 0 else last
    for n in range(first, last):
        _pose_rings(transforms[n], ring_joints, rest, frames, points, S, n_drawn, n_directed,
                    n_points)
        total = 0.0
        for c in range(n_cameras):
            if not has_mask[c]:
                continue
            width, height = sizes[c, 0], sizes[c, 1]
            _outline_pixels(S, points, n_directed, n_drawn, n_points, shared, Ks[c], dists[c],
                            Rs[c], ts[c], eyes[c], scales[c])
            left, right, top, bottom = np.inf, -np.inf, np.inf, -np.inf
            r = still_of[n] if mode != _ALONE else 0
            if mode == _ON_STILL:
                left, right = still_boxes[r, c, 0], still_boxes[r, c, 1]
                top, bottom = still_boxes[r, c, 2], still_boxes[r, c, 3]
            for p in range(n_drawn):
                left, right = min(left, S[_BOX, p]), max(right, S[_BOX + 1, p])
                top, bottom = min(top, S[_BOX + 2, p]), max(bottom, S[_BOX + 3, p])
            x0, x1, y0, y1 = _window(left, right, top, bottom, width, height)
            drawn = x1 >= x0 and y1 >= y0
            # a row and a word more all round: the contour test reads neighbours
            k0, k1 = (x0 >> 6) + 1, (x1 >> 6) + 1
            target = rows
            if mode == _DRAW_STILL:
                still_boxes[r, c, 0], still_boxes[r, c, 1] = left, right
                still_boxes[r, c, 2], still_boxes[r, c, 3] = top, bottom
                target = still[r, c]
            elif drawn and mode == _ON_STILL:
                rows[y0:y1 + 3, k0 - 1:k1 + 2] = still[r, c, y0:y1 + 3, k0 - 1:k1 + 2]
            elif drawn:
                rows[y0:y1 + 3, k0 - 1:k1 + 2] = 0
            if drawn:  # one call, so that the filler is inlined (and compiled) once
                _fill_quads(target, S, quads, n_frusta, links, x0, x1, y0, y1)
            if mode == _DRAW_STILL:
                continue
            area, outside, covered, contour, chamfer = 0, 0, 0, 0, 0.0
            if drawn:
                area, covered, contour, chamfer = _count_pixels(rows, mask_bits[c],
                                                                edge_distance[c], y0, y1, k0,
                                                                k1, cap)
                outside = area - covered
            outside_fraction = outside / area if area > 0 else 1.0
            uncovered = (areas[c] - covered) / areas[c] if areas[c] > 0 else 0.0
            chamfer_mean = chamfer / contour / cap if contour > 0 else 1.0
            total += silhouette_weight * (outside_fraction + uncovered) + edge_weight * chamfer_mean
        out[n] = -sharpness * total


def _score(kernel, arguments: tuple) -> None:
    """``kernel(*arguments, 0, n)`` over the n poses (``arguments[0]``), in threads where
    there are several."""
    n, threads = len(arguments[0]), numba.get_num_threads()
    if threads > 1 and n >= PARALLEL_FROM:
        _in_threads(kernel, arguments, n, threads)
    else:
        # first and last given: numba's dispatch of omitted arguments costs 0.25 ms a call
        kernel(*arguments, 0, n)


def _in_threads(kernel, arguments: tuple, n: int, threads: int) -> None:
    """``kernel(*arguments, first, last)`` over ``threads`` blocks of the n particles, in
    Python threads (the kernel releases the GIL). numba's ``parallel=True`` did the same
    but compiled the kernel into its own gufunc again: 24 of a cold start's 54 s."""
    pool = _thread_pool(threads)
    bounds = [(k * n // threads, (k + 1) * n // threads) for k in range(threads)]
    for future in [pool.submit(kernel, *arguments, first, last) for first, last in bounds]:
        future.result()


@functools.cache
def _thread_pool(threads: int) -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=threads, thread_name_prefix="pfmocap-kernel")


class SilhouetteEdgeLikelihood:
    """Batched silhouette+edge likelihood of a body model's ring chain."""

    kind = "silhouette+edge"

    def __init__(self, model, beta: np.ndarray, cameras: CameraRig,
                 settings: SilhouetteEdgeSettings = SilhouetteEdgeSettings(),
                 chain=None) -> None:
        """``chain`` overrides the model's ring chain of ``beta`` (e.g. a linearised one);
        settings without extra levels get the cameras' own (:func:`extra_levels`)."""
        self.model, self.beta, self.cameras = model, model.check_shape(beta), cameras
        if settings.extra_levels is None:
            settings = replace(settings, extra_levels=extra_levels(cameras))
        self.settings = settings
        self._scales = 2.0 ** np.array(settings.camera_levels(len(cameras)), dtype=np.float64)
        self._Ks, self._dists, self._Rs, self._ts, self._eyes = CameraRig(cameras).arrays()
        self._no_rests = (np.zeros((1, 1, 1, 1), dtype=np.uint64), np.zeros((1, 1, 4)),
                          np.zeros(1, dtype=np.int64))
        self._take_shape(self.beta, chain)

    def with_shape(self, beta: np.ndarray, chain=None) -> SilhouetteEdgeLikelihood:
        """The same likelihood (cameras, settings) of another shape ``beta`` (its ring
        chain the model's, or ``chain``): what the initialiser's shape searches build for
        each of hundreds of shapes, without working out the cameras again."""
        out = copy.copy(self)
        out._take_shape(self.model.check_shape(beta), chain)
        return out

    def _take_shape(self, beta: np.ndarray, chain) -> None:
        """Shape ``beta``'s skeleton and ring chain (the model's, or ``chain``), and the
        kernel's tables of the chain."""
        self.beta = beta
        self.chain = self.model.ring_chain(beta) if chain is None else chain
        self.skeleton = self.model.skeleton_for(beta)
        rings = self.chain.rings
        if rings.shape[0] > MAX_FRUSTA or rings.shape[2] > MAX_RING_POINTS:
            raise InputError(f"the silhouette+edge kernel takes at most {MAX_FRUSTA} frusta of "
                             f"{MAX_RING_POINTS} ring points, the ring chain has "
                             f"{rings.shape[0]} of {rings.shape[2]}")
        links = np.asarray(self.chain.links, dtype=np.int64).reshape(-1, 2)
        shared = self.chain.shared_links()
        self._shared = np.ascontiguousarray(links[shared])  # chords in common
        self._links = np.ascontiguousarray(links[~shared])  # quadrilaterals between
        self._every_quad = np.arange(rings.shape[0] + len(self._links))
        self._chain_joints = np.unique(self.chain.joints)
        self._parts: dict[bytes, MovingPart | None] = {}
        self._block, self._block_rests = None, None

    @property
    def level(self) -> int:
        """The pyramid level compared at, at the reference scale."""
        return self.settings.level

    def at_level(self, level: int) -> SilhouetteEdgeLikelihood:
        """The same likelihood (model, shape, ring chain, weights, extra levels) at pyramid
        ``level``."""
        return SilhouetteEdgeLikelihood(self.model, self.beta, self.cameras,
                                        replace(self.settings, level=level), chain=self.chain)

    def maps(self, observation: Observation) -> LevelMaps:
        if observation.n_cameras != len(self.cameras):
            raise InputError(f"the observation has {observation.n_cameras} cameras, the "
                             f"likelihood {len(self.cameras)}")
        return level_maps(observation, self.settings)

    def log_likelihood(self, states: np.ndarray, observation: Observation) -> np.ndarray:
        """log p(y | x) (N,) of states (N, D)."""
        transforms, _ = self.skeleton.forward_kinematics(np.atleast_2d(states))
        return self.log_likelihood_of_transforms(transforms, observation)

    def log_likelihood_of_transforms(self, transforms: np.ndarray,
                                     observation: Observation) -> np.ndarray:
        """log p(y | x) (N,) of the states' joint transforms (forward kinematics done)."""
        maps = self.maps(observation)
        out = np.empty(len(transforms))
        s, chain = self.settings, self.chain
        common = (self._Ks, self._dists, self._Rs, self._ts, self._eyes, self._scales,
                  maps.mask_bits, maps.sizes, maps.areas, maps.edge_distance, maps.has_mask,
                  s.silhouette_weight, s.edge_weight, s.edge_cap_px, s.sharpness)
        rests = self._rests_of(transforms, maps)
        if rests is None:
            arguments = (transforms, chain.joints, chain.rings, chain.centres, self._shared,
                         self._links, *common, chain.rings.shape[0], chain.rings.shape[0],
                         self._every_quad, *self._no_rests, _ALONE, out)
        else:
            rests, slots, new = rests
            part = rests.part
            ordered = part.chain(chain.joints, chain.rings, chain.centres)
            if len(new):  # each new rest drawn from one of its poses, the whole outline
                n_frusta = chain.rings.shape[0]
                _score(_silhouette_edge_kernel, (transforms[new], *ordered, *common,
                                                 n_frusta, n_frusta, part.resting,
                                                 rests.still, rests.boxes, slots[new],
                                                 _DRAW_STILL, np.empty(len(new))))
            arguments = (transforms, *ordered, *common, part.n_drawn, part.n_directed,
                         part.moving,
                         rests.still, rests.boxes, slots, _ON_STILL, out)
        _score(_silhouette_edge_kernel, arguments)
        return out

    @contextmanager
    def varying(self, dofs: np.ndarray):
        """A block of scores in which the poses differ from others scored in it in the
        state's ``dofs`` alone (partitioned sampling's group, say): each rest of the body
        (what those DOFs do not move) is drawn once in the block, under the exact
        transforms of its joints. The scores are the same whatever the poses."""
        moved = np.zeros(self.skeleton.n_joints, dtype=bool)
        layout, parents = self.skeleton.layout, self.skeleton.parents
        for j in range(self.skeleton.n_joints):  # parents first
            owns = np.isin(np.arange(layout.slices[j].start, layout.slices[j].stop), dofs)
            moved[j] = owns.any() or (parents[j] >= 0 and moved[parents[j]])
        part = self._moving_part(moved[self.chain.joints])
        previous = self._block
        self._block = None if part is None else (np.flatnonzero(~moved), part)
        try:
            yield
        finally:
            self._block = previous
            if previous is None:
                self._block_rests = None  # their memory back

    def _rests_of(self, transforms: np.ndarray, maps: LevelMaps):
        """(the rests, each pose's rest (N,), the poses whose rest is new), where the poses
        share rests: in a :meth:`varying` block, or a batch alike but in a part (the
        initialiser's limb searches: the rest of the body alike to the bit); else None."""
        picture = (len(self.cameras), maps.edge_distance.shape[1] + 2, maps.mask_bits.shape[2])
        if self._block is not None:
            still_joints, part = self._block
            rests = self._block_rests
            if rests is None or rests.part is not part or rests.picture != picture \
                    or not np.array_equal(rests.has_mask, maps.has_mask):
                rests = self._block_rests = Rests(still_joints, part, picture, maps.has_mask)
            found = rests.slots(transforms)
            if found is not None:
                return rests, *found
        part = self._part_alike(transforms)
        if part is None:
            return None
        rests = Rests(np.zeros(0, dtype=np.int64), part, picture, maps.has_mask)
        return rests, *rests.slots(transforms)

    def _part_alike(self, transforms: np.ndarray) -> MovingPart | None:
        """The part (:func:`~pfmocap.likelihood.rests.moving_part`) of a batch of poses
        (N, J, 4, 4) alike elsewhere to the bit, or None."""
        root = self.chain.joints[0]
        if len(transforms) < STILL_FROM or not (transforms[:, root] == transforms[0, root]).all():
            return None
        used = self._chain_joints
        alike = np.ones(transforms.shape[1], dtype=bool)
        alike[used] = (transforms[:, used] == transforms[:1, used]).all(axis=(0, 2, 3))
        return self._moving_part(~alike[self.chain.joints])

    def _moving_part(self, moved: np.ndarray) -> MovingPart | None:
        """:func:`~pfmocap.likelihood.rests.moving_part` of the frusta ``moved`` (P,), kept
        for the next batch that moves them (a search's every layer does)."""
        key = moved.tobytes()
        if key not in self._parts:
            self._parts[key] = moving_part(moved, self._shared, self._links)
        return self._parts[key]
