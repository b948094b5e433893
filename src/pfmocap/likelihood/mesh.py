"""The silhouette+edge likelihood of the body's whole mesh, for a few poses at a time.

The same score as :mod:`pfmocap.likelihood.silhouette_edge` (outside + uncovered area
and the chamfer to the picture's edges, −λ Σ over the cameras), with the model's own
silhouette instead of its ring chain: ~2 ms a pose on four 656 × 490 cameras at level
0 (one thread) against ~0.05 ms, but without the rings' gaps and inscribed widths
(at the truth of the clean benchmark sessions the mesh scores −8 … −13 at level 0, our
initialised pairs of shape and pose −18 … −29, where on the rings our pairs score
above the truth, and at level 1 the mesh hardly tells them apart; design notes). Only
the box round the mask and the model is filled and counted, from the winding number of
the outline of the triangles turned one way in the picture (a twentieth of the mesh's
edges, not its 27,420 triangles): the surface must be closed and consistently wound
(the pca body's is). A Gaussian on the mesh's lowest vertex can stand it on the floor,
as :class:`pfmocap.tracking.floor.FloorContact` does the rings.
"""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import CameraRig, camera_scalars
from pfmocap.likelihood.silhouette_edge import (
    SilhouetteEdgeSettings,
    _in_threads,
    _level_pixel,
    extra_levels,
    level_maps,
)
from pfmocap.vision.observation import Observation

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
        self._faces = np.ascontiguousarray(model.faces, dtype=np.int64)
        self._edge_vertices, self._edge_faces = mesh_edges(self._faces)
        self._boxes = None

    def log_likelihood(self, beta: np.ndarray, states: np.ndarray,
                       observation: Observation) -> np.ndarray:
        """Scores (N,) of poses ``states`` (N, D) of shape ``beta``."""
        return self.log_likelihood_of_surfaces(
            self.model.vertices(beta, np.atleast_2d(states)), observation)

    def log_likelihood_of_surfaces(self, surfaces: np.ndarray,
                                   observation: Observation) -> np.ndarray:
        """Scores (N,) of posed surfaces (N, V, 3) of the model's mesh (each its own shape,
        say), in threads where there are several."""
        surfaces = np.ascontiguousarray(surfaces, dtype=np.float64)
        out = np.empty(len(surfaces))
        arguments = (surfaces, *self._kernel_arguments(observation), out)
        threads = min(numba.get_num_threads(), len(surfaces))
        if threads > 1:
            _in_threads(_mesh_kernel, arguments, len(surfaces), threads)
        else:
            _mesh_kernel(*arguments, 0, len(surfaces))
        return out

    def log_likelihood_of_shapes(self, betas: np.ndarray, states: np.ndarray,
                                 observation: Observation) -> np.ndarray:
        """Scores (N,) of poses ``states`` (N, D), each of its own shape ``betas`` (N, B)
        (the model's ``vertices_of_shapes``): the shapes blended here, then in threads
        where there are several, each posing the surfaces of its block as well as
        scoring them."""
        blends, states = self.model.blend_shapes(betas), np.atleast_2d(states)
        arguments = self._kernel_arguments(observation)
        out = np.empty(len(states))

        def block(first: int, last: int) -> None:
            surfaces = np.ascontiguousarray(self.model.pose_blends(
                [part[first:last] for part in blends], states[first:last]), dtype=np.float64)
            _mesh_kernel(surfaces, *arguments, out[first:last], 0, last - first)

        threads = min(numba.get_num_threads(), len(states))
        if threads > 1:
            _in_threads(block, (), len(states), threads)
        else:
            block(0, len(states))
        return out

    def _kernel_arguments(self, observation: Observation) -> tuple:
        """The kernel's arguments between the surfaces and the scores, for ``observation``
        (the masks' boxes found once a frame)."""
        settings = self.settings
        maps = level_maps(observation, settings)
        if self._boxes is None or self._boxes[0] is not maps:
            self._boxes = (maps, np.array([_box(maps.mask(c)) for c in range(len(maps.masks))],
                                          dtype=np.int64))
        return (self._faces, self._edge_vertices, self._edge_faces, self._Ks, self._dists,
                self._Rs, self._ts, self._scales, maps.masks, maps.edge_distance, maps.sizes,
                maps.has_mask, self._boxes[1], settings.silhouette_weight,
                settings.edge_weight, settings.edge_cap_px, settings.sharpness,
                np.nan if self.floor_sigma is None else float(self.floor_sigma))


def mesh_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each edge of a closed, consistently wound triangle mesh once: its two vertices
    (E, 2), in the order the first of its faces runs along it, and its two faces (E, 2),
    that one and the face across (which runs the other way). Raises InputError where an
    edge has not exactly one face each way (the surface is open, or wound inconsistently)."""
    faces = np.asarray(faces, dtype=np.int64)
    n_vertices = int(faces.max()) + 1 if faces.size else 0
    starts = faces.ravel()
    ends = np.roll(faces, -1, axis=1).ravel()  # a → b, b → c, c → a of each face
    owners = np.repeat(np.arange(len(faces)), 3)
    keys, reverse = starts * n_vertices + ends, ends * n_vertices + starts
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    across = np.searchsorted(sorted_keys, reverse)
    found = across < len(keys)
    found[found] = sorted_keys[across[found]] == reverse[found]
    if np.any(sorted_keys[1:] == sorted_keys[:-1]) or not found.all():
        raise InputError("the mesh is not a closed, consistently wound surface: an edge has "
                         "not exactly one face running each way along it")
    once = starts < ends
    return (np.stack([starts[once], ends[once]], axis=1),
            np.stack([owners[once], owners[order[across[once]]]], axis=1))


@numba.njit(cache=True, inline="always", error_model="numpy")
def _wind_outline(winding, px, py, faces, edge_vertices, edge_faces, front, u0, v0):
    """The silhouette of a closed surface's projection (``px``, ``py``: its vertices'
    pixels) into ``winding`` (h, w + 1) of zeros, pixel (u0 + x, v0 + y) at [y, x]:
    nonzero where covered.

    The triangles turned one way in the picture (``front``, set here) cover the
    silhouette of a closed surface, and the number covering a point is the winding
    number about it of their boundary: the outline, the edges between a face turned that
    way and one not, run as the former runs them. Each outline edge adds its direction
    (±1) at each row it crosses (pixel centres lo ≤ y < hi), from the first pixel at or
    right of the crossing; the rows' running sums are then the winding numbers. The
    pixels are those of the faces' triangles (inside or on) but for centres exactly on
    the outline (a pixel's right neighbour of the crossing is in, the left one not)."""
    for f in range(faces.shape[0]):
        a, b, d = faces[f, 0], faces[f, 1], faces[f, 2]
        front[f] = ((px[b] - px[a]) * (py[d] - py[a]) - (py[b] - py[a]) * (px[d] - px[a])
                    > 0.0)
    h, w = winding.shape[0], winding.shape[1] - 1
    for e in range(edge_vertices.shape[0]):
        turned = front[edge_faces[e, 0]]
        if turned == front[edge_faces[e, 1]]:
            continue
        a, b = edge_vertices[e, 0], edge_vertices[e, 1]
        if not turned:  # run as the face turned that way runs it
            a, b = b, a
        ax, ay, bx, by = px[a] - u0, py[a] - v0, px[b] - u0, py[b] - v0
        if ay == by:
            continue
        step = 1 if by > ay else -1
        low, high = min(ay, by), max(ay, by)
        slope = (bx - ax) / (by - ay)
        for y in range(max(int(np.ceil(low)), 0), min(int(np.ceil(high)), h)):
            first = np.ceil(ax + (y - ay) * slope)  # the first pixel at or right of it
            winding[y, int(min(max(first, 0.0), float(w)))] += step
    for y in range(h):
        running = 0
        for x in range(w):
            running += winding[y, x]
            winding[y, x] = running


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _mesh_kernel(surfaces, faces, edge_vertices, edge_faces, Ks, dists, Rs, ts, scales, masks,
                 edge_distance, sizes, has_mask, boxes, silhouette_weight, edge_weight, cap,
                 sharpness, floor_sigma, out, first, last):
    """Scores of surfaces first … last − 1 into ``out``: in each camera with a mask, the
    vertices projected, the silhouette found in the box round the mask and the model
    (MARGIN pixels round the model) from the outline's winding numbers
    (:func:`_wind_outline`; ``edge_vertices``, ``edge_faces``: :func:`mesh_edges`), then
    its area, the part on the mask, its contour (pixels with a 4-neighbour off
    it; beyond the box is off) and their capped edge distances counted — what
    :func:`pfmocap.likelihood.silhouette_edge.camera_errors` counts; ``floor_sigma`` NaN
    for no floor term."""
    n_vertices = surfaces.shape[1]
    columns = np.empty((3, n_vertices))  # x, y, z rows: the projection's loop vectorises
    px, py = np.empty(n_vertices), np.empty(n_vertices)
    front = np.empty(faces.shape[0], dtype=np.bool_)
    for n in range(first, last):
        vertices = surfaces[n]
        for i in range(n_vertices):
            columns[0, i], columns[1, i], columns[2, i] = vertices[i, 0], vertices[i, 1], \
                vertices[i, 2]
        total = 0.0
        for c in range(masks.shape[0]):
            if not has_mask[c]:
                continue
            camera = camera_scalars(Ks[c], dists[c], Rs[c], ts[c], scales[c])
            low_x = low_y = np.inf
            high_x = high_y = -np.inf
            for i in range(n_vertices):
                px[i], py[i] = _level_pixel(camera, columns[0, i], columns[1, i], columns[2, i])
            for i in range(n_vertices):
                x, y = px[i], py[i]
                if x == x:  # NaN behind the camera: left out of the box, as np.nanmin does
                    low_x, high_x = min(low_x, x), max(high_x, x)
                if y == y:
                    low_y, high_y = min(low_y, y), max(high_y, y)
            width, height = sizes[c, 0], sizes[c, 1]
            u0, v0, u1, v1 = 0, 0, boxes[c, 2], boxes[c, 3]  # nothing in front: the mask's
            if low_x <= high_x and low_y <= high_y:
                u0 = max(min(int(np.floor(low_x)) - MARGIN, boxes[c, 0]), 0)
                v0 = max(min(int(np.floor(low_y)) - MARGIN, boxes[c, 1]), 0)
                u1 = min(max(int(np.ceil(high_x)) + MARGIN + 1, boxes[c, 2]), width)
                v1 = min(max(int(np.ceil(high_y)) + MARGIN + 1, boxes[c, 3]), height)
            w, h = u1 - u0, v1 - v0
            winding = np.zeros((h, w + 1), dtype=np.int32)
            _wind_outline(winding, px, py, faces, edge_vertices, edge_faces, front, u0, v0)
            area, covered, mask_area, contour, chamfer = 0, 0, 0, 0, 0.0
            for y in range(h):
                for x in range(w):
                    on_mask = masks[c, v0 + y, u0 + x] != 0
                    mask_area += on_mask
                    if winding[y, x] == 0:
                        continue
                    area += 1
                    covered += on_mask
                    if (x == 0 or y == 0 or x == w - 1 or y == h - 1
                            or winding[y, x - 1] == 0 or winding[y, x + 1] == 0
                            or winding[y - 1, x] == 0 or winding[y + 1, x] == 0):
                        contour += 1
                        chamfer += min(np.float64(edge_distance[c, v0 + y, u0 + x]), cap)
            outside = (area - covered) / area if area else 1.0
            uncovered = (mask_area - covered) / mask_area if mask_area else 0.0
            chamfer_mean = chamfer / contour / cap if contour else 1.0
            total += silhouette_weight * (outside + uncovered) + edge_weight * chamfer_mean
        out[n] = -sharpness * total
        if floor_sigma == floor_sigma:
            lowest = np.inf
            for i in range(n_vertices):
                lowest = min(lowest, vertices[i, 2])
            out[n] -= 0.5 * (lowest / floor_sigma) ** 2
