"""The silhouette+edge likelihood of the body's whole mesh, for a few poses at a time.

The same score as :mod:`pfmocap.likelihood.silhouette_edge` (outside + uncovered area
and the chamfer to the picture's edges, −λ Σ over the cameras), with the model's own
triangles rasterised instead of its ring chain: ~8 ms a pose on four 656 × 490
cameras at level 0 against ~0.1 ms, but without the rings' gaps and inscribed widths
(at the truth of the clean benchmark sessions the mesh scores −8 … −13 at level 0, our
initialised pairs of shape and pose −18 … −29, where on the rings our pairs score
above the truth, and at level 1 the mesh hardly tells them apart; design notes). Only
the box round the mask and the model is rasterised and counted, and only the triangles
turned one way in the picture: the surface must be closed (the pca body's is). A
Gaussian on the mesh's lowest vertex can stand it on the floor, as
:class:`pfmocap.tracking.floor.FloorContact` does the rings.
"""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.geometry.camera import CameraRig, camera_scalars
from pfmocap.likelihood.silhouette_edge import (
    SilhouetteEdgeSettings,
    _level_pixel,
    camera_errors,
    extra_levels,
    level_maps,
)
from pfmocap.vision.observation import Observation
from pfmocap.vision.raster import rasterise

MARGIN = 2  # pixels round the model's projection, so its outline is not cut by the box


def _box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(u0, v0, u1, v1): the mask's bounding box, ends excluded (empty: the first pixel)."""
    rows, columns = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return 0, 0, 1, 1
    return int(columns[0]), int(rows[0]), int(columns[-1]) + 1, int(rows[-1]) + 1


class MeshLikelihood:
    """log p(masks, edges | shape, pose) of the model's mesh."""

    def __init__(self, model, cameras, level: int = 0, floor_sigma: float | None = None,
                 extra: tuple[int, ...] | None = None) -> None:
        """``level`` at the reference scale, each camera adding its ``extra`` halvings
        (default: the cameras' own, :func:`pfmocap.likelihood.silhouette_edge.extra_levels`);
        ``floor_sigma`` (m): the spread of the lowest vertex about z = 0; None: no floor."""
        self.model, self.cameras = model, cameras
        self.settings = SilhouetteEdgeSettings(
            level=level, extra_levels=extra_levels(cameras) if extra is None else tuple(extra))
        self._scales = 2.0 ** np.array(self.settings.camera_levels(len(cameras)), dtype=float)
        self.floor_sigma = floor_sigma
        self._Ks, self._dists, self._Rs, self._ts, _ = CameraRig(cameras).arrays()
        self._boxes = None

    def log_likelihood(self, beta: np.ndarray, states: np.ndarray,
                       observation: Observation) -> np.ndarray:
        """Scores (N,) of poses ``states`` (N, D) of shape ``beta``."""
        settings = self.settings
        maps = level_maps(observation, settings)
        if self._boxes is None or self._boxes[0] is not maps:  # the masks' boxes, once a frame
            self._boxes = (maps, [_box(maps.mask(c)) for c in range(len(maps.masks))])
        boxes = self._boxes[1]
        surfaces = self.model.vertices(beta, np.atleast_2d(states))
        out = np.empty(len(surfaces))
        for i, vertices in enumerate(surfaces):
            total = 0.0
            for c in range(len(self.cameras)):
                if not maps.has_mask[c]:
                    continue
                pixels = _project(vertices, self._Ks[c], self._dists[c], self._Rs[c],
                                  self._ts[c], self._scales[c])
                # only the box round the mask and the model matters (and is rasterised)
                width, height = maps.sizes[c]
                low = np.floor(np.nanmin(pixels, axis=0)).astype(int) - MARGIN
                high = np.ceil(np.nanmax(pixels, axis=0)).astype(int) + MARGIN + 1
                u0, v0 = max(min(low[0], boxes[c][0]), 0), max(min(low[1], boxes[c][1]), 0)
                u1 = min(max(high[0], boxes[c][2]), width)
                v1 = min(max(high[1], boxes[c][3]), height)
                # a closed surface's silhouette is covered as well by the triangles
                # turned one way in the picture alone (every ray in crosses it twice)
                silhouette = rasterise(pixels - np.array([u0, v0]),
                                       self.model.faces[_one_way(pixels, self.model.faces)],
                                       (u1 - u0, v1 - v0))
                outside, uncovered, chamfer = camera_errors(
                    silhouette, maps.mask(c)[v0:v1, u0:u1],
                    maps.distance(c)[v0:v1, u0:u1], settings)
                total += (settings.silhouette_weight * (outside + uncovered)
                          + settings.edge_weight * chamfer)
            out[i] = -settings.sharpness * total
            if self.floor_sigma is not None:
                out[i] -= 0.5 * (vertices[:, 2].min() / self.floor_sigma) ** 2
        return out


@numba.njit(cache=True)
def _project(points, K, dist, R, t, scale):
    """Pixels (V, 2) of the pyramid level (``scale`` = 2^level) of world points (V, 3), as
    :meth:`pfmocap.geometry.camera.Camera.project` then
    :func:`pfmocap.likelihood.silhouette_edge.level_pixels` (NaN at or behind the camera)."""
    camera = camera_scalars(K, dist, R, t, scale)
    out = np.empty((len(points), 2))
    for i in range(len(points)):
        out[i, 0], out[i, 1] = _level_pixel(camera, points[i, 0], points[i, 1], points[i, 2])
    return out


@numba.njit(cache=True)
def _one_way(pixels, faces):
    """Whether each triangle (F,) runs counter-clockwise in the picture (positive area)."""
    out = np.empty(len(faces), dtype=np.bool_)
    for f in range(len(faces)):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        out[f] = ((pixels[b, 0] - pixels[a, 0]) * (pixels[c, 1] - pixels[a, 1])
                  - (pixels[b, 1] - pixels[a, 1]) * (pixels[c, 0] - pixels[a, 0])) > 0.0
    return out
