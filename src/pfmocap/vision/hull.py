"""Agreement between the cameras' masks: a coarse visual hull on a fixed voxel grid.

Each voxel centre of a grid over the capture volume (the part of the space that at least
:data:`MIN_VIEWS` cameras see, from the floor to :data:`CEILING`) is projected once into
every camera's picture, at a reduced scale; a frame's hull is then a gather per camera:
a voxel is occupied when it falls inside the masks of every camera that sees it but at
most ``misses`` of them. Projected back, the hull tells, in each camera, which parts of a
mask the other cameras agree with — the subject — and which they do not: a bystander
seen by two cameras, a moving object, a ghost.

Points tested against the hull at full resolution (:func:`in_every_mask`) serve the
tracker's exploration (:func:`hull_consistent`: is a limb's guess inside every mask?) and
the initialiser (:func:`hull_top`: how tall is the person, from cameras looking down?).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pfmocap.geometry.camera import CameraRig

MIN_VIEWS = 3  # cameras that must see a voxel
CEILING = 2.4  # m: the top of the capture volume
VOXEL = 0.04  # m
SCALE = 8  # the hull works on pictures this many times smaller


@dataclass
class VoxelGrid:
    """Voxel centres (V, 3) and, per camera, the flat index of each centre's pixel in the
    reduced picture (C, V) int64 (−1 where the camera does not see it)."""

    centres: np.ndarray
    pixels: np.ndarray
    shapes: list[tuple[int, int]]  # the reduced pictures' (height, width)
    seen: np.ndarray  # (V,) how many cameras see each voxel


def _reduced(size: tuple[int, int], scale: int) -> tuple[int, int]:
    return (size[1] + scale - 1) // scale, (size[0] + scale - 1) // scale


def _pixel_indices(rig: CameraRig, points: np.ndarray, scale: int) -> np.ndarray:
    out = np.full((len(rig), len(points)), -1, dtype=np.int64)
    for c, camera in enumerate(rig):
        height, width = _reduced(camera.size, scale)
        pixels = camera.project(points)
        in_front = (points @ camera.R.T + camera.t)[:, 2] > 0.05
        ok = in_front & np.isfinite(pixels).all(axis=1)
        pixels = np.where(ok[:, None], pixels, -1.0)
        u = np.floor((pixels[:, 0] + 0.5) / scale).astype(np.int64)
        v = np.floor((pixels[:, 1] + 0.5) / scale).astype(np.int64)
        ok &= (pixels[:, 0] >= -0.5) & (pixels[:, 0] < camera.size[0] - 0.5)
        ok &= (pixels[:, 1] >= -0.5) & (pixels[:, 1] < camera.size[1] - 0.5)
        out[c, ok] = v[ok] * width + u[ok]
    return out


def voxel_grid(rig: CameraRig, voxel: float = VOXEL, scale: int = SCALE,
               ceiling: float = CEILING) -> VoxelGrid:
    """The grid over the volume that :data:`MIN_VIEWS` cameras see (see the module)."""
    centres = np.array([c.centre for c in rig])
    reach = max(np.linalg.norm(centres[:, :2] - centres[:, :2].mean(axis=0), axis=1).max(),
                1.0)
    middle = centres[:, :2].mean(axis=0)
    coarse = 0.1
    axes = [np.arange(middle[0] - reach, middle[0] + reach, coarse),
            np.arange(middle[1] - reach, middle[1] + reach, coarse),
            np.arange(0.0, ceiling + coarse / 2, coarse)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    views = (_pixel_indices(rig, points, scale) >= 0).sum(axis=0)
    inside = points[views >= min(MIN_VIEWS, len(rig))]
    if not len(inside):
        inside = points
    low, high = inside.min(axis=0) - coarse, inside.max(axis=0) + coarse
    low[2], high[2] = 0.0, ceiling
    axes = [np.arange(lo + voxel / 2, hi, voxel) for lo, hi in zip(low, high, strict=True)]
    points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    pixels = _pixel_indices(rig, points, scale)
    seen = (pixels >= 0).sum(axis=0)
    keep = seen >= min(MIN_VIEWS, len(rig))
    return VoxelGrid(points[keep], np.ascontiguousarray(pixels[:, keep]),
                     [_reduced(c.size, scale) for c in rig], seen[keep])


def reduce_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A mask at the hull's reduced scale: a pixel is set where any of its block is."""
    return cv2.resize(mask.astype(np.uint8), shape[::-1], interpolation=cv2.INTER_AREA) > 0


def occupied(grid: VoxelGrid, masks: list[np.ndarray], misses: int = 1) -> np.ndarray:
    """Which voxels (V,) the reduced masks agree on: inside the masks of every camera that
    sees them but at most ``misses``."""
    inside = np.zeros(len(grid.centres), dtype=np.int64)
    for c, mask in enumerate(masks):
        flat = mask.ravel()
        index = grid.pixels[c]
        ok = index >= 0
        inside[ok] += flat[index[ok]]
    return inside >= grid.seen - misses


def hull_silhouettes(grid: VoxelGrid, voxels: np.ndarray, dilate: int = 1
                     ) -> list[np.ndarray]:
    """The occupied voxels projected into each camera's reduced picture (dilated by
    ``dilate`` pixels, the voxels' own size)."""
    out = []
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * dilate + 1,) * 2)
    for c, shape in enumerate(grid.shapes):
        picture = np.zeros(shape[0] * shape[1], dtype=np.uint8)
        index = grid.pixels[c][voxels]
        picture[index[index >= 0]] = 1
        picture = picture.reshape(shape)
        out.append(cv2.dilate(picture, kernel) > 0 if dilate else picture > 0)
    return out


def in_every_mask(points: np.ndarray, cameras, masks, unseen_inside: bool) -> np.ndarray:
    """(N,) whether each world point (N, 3) projects inside the mask of every camera that
    has one (pixels rounded to the nearest); a point a camera does not see (outside its
    picture, or behind it) passes that camera with ``unseen_inside``, else fails it."""
    inside = np.ones(len(points), dtype=bool)
    for camera, mask in zip(cameras, masks, strict=True):
        if mask is None:
            continue
        pixels = camera.project(points)
        height, width = mask.shape
        with np.errstate(invalid="ignore"):
            x, y = np.floor(pixels[:, 0] + 0.5), np.floor(pixels[:, 1] + 0.5)
            seen = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (x < width) & (y >= 0) \
                & (y < height)
        hit = np.full(len(points), unseen_inside)
        hit[seen] = mask[y[seen].astype(int), x[seen].astype(int)].astype(bool)
        inside &= hit
    return inside


def hull_consistent(points: np.ndarray, cameras, masks) -> np.ndarray:
    """(N,) whether each world point (N, 3) falls on the mask of every camera whose
    picture it projects into (cameras without a mask, or not seeing it, do not object)."""
    return in_every_mask(points, cameras, masks, unseen_inside=True)


HULL_RADIUS = 0.3  # m: round the body's centre, where the hull's top is looked for


def hull_top(cameras, masks, centre: np.ndarray, radius: float = HULL_RADIUS,
             step: float = 0.02, dz: float = 0.005, z_max: float = 2.6) -> float | None:
    """The top (m) of the masks' visual hull over the body: the highest point, on the
    verticals within ``radius`` of ``centre``, whose projection falls inside every mask
    (cameras without a mask left out); None when no point is. From cameras looking down
    no mask shows the top of the head, but their hull still closes over it."""
    if all(mask is None for mask in masks):
        return None
    offsets = np.arange(-radius, radius + step / 2, step)
    x, y, z = np.meshgrid(centre[0] + offsets, centre[1] + offsets,
                          np.arange(0.0, z_max, dz), indexing="ij")
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    inside = in_every_mask(points, cameras, masks, unseen_inside=False)
    return float(points[inside, 2].max()) if inside.any() else None
