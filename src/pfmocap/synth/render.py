"""A z-buffered triangle renderer for synthetic sessions.

Per camera it gives the silhouette mask, a depth map (camera z, metres), a
body-part label map and a shaded colour image: each part its colour (skin,
shirt, trousers, shoes), lit by a directional light plus ambient with smoothly
interpolated normals, over a textured room (checkered floor, walls) that
carries the body's shadow. Vertices are projected with the camera's full model
(distortion included) and triangles filled between the projected corners, with
depth interpolated perspective-correctly (1/z linear in the image).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from pfmocap.geometry.camera import Camera
from pfmocap.vision.raster import rasterise

#: BGR colours (0–1) of the part groups, for OpenCV's channel order.
PART_COLOURS = {
    "skin": (0.55, 0.66, 0.85), "shirt": (0.62, 0.32, 0.18), "trousers": (0.25, 0.22, 0.2),
    "shoes": (0.12, 0.12, 0.14),
}
#: which colour each standard joint's surface wears
JOINT_CLOTHES = {
    "pelvis": "trousers", "spine": "shirt", "thorax": "shirt", "neck": "skin", "head": "skin",
    "clavicle": "shirt", "shoulder": "shirt", "elbow": "skin", "wrist": "skin",
    "hip": "trousers", "knee": "trousers", "ankle": "shoes", "toe": "shoes",
}
LIGHT = np.array([0.35, -0.55, 0.76])  # towards the light: above, in front, to the left
AMBIENT, DIFFUSE = 0.35, 0.65
SHADOW_DARKENING = 0.55


@dataclass
class Rendering:
    """One camera's view: ``image`` (H, W, 3) uint8 BGR, ``mask`` (H, W) bool, ``depth``
    (H, W) float32 (inf off the body), ``labels`` (H, W) int16 (−1 off the body), and
    ``shadow`` (H, W) bool, where the body's shadow darkens the visible floor."""

    image: np.ndarray
    mask: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    shadow: np.ndarray


@numba.njit(cache=True)
def _render_kernel(pixels, depth_of_vertex, normals, faces, face_labels, colours, light,
                   ambient, diffuse, image, zbuffer, labels):
    height, width = zbuffer.shape
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        za, zb, zc = depth_of_vertex[a], depth_of_vertex[b], depth_of_vertex[c]
        if not (za > 0.0 and zb > 0.0 and zc > 0.0):
            continue
        ax, ay = pixels[a, 0], pixels[a, 1]
        bx, by = pixels[b, 0], pixels[b, 1]
        cx, cy = pixels[c, 0], pixels[c, 1]
        area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if not (area > 0.0 or area < 0.0):
            continue
        inverse_area = 1.0 / area
        x0 = max(int(np.ceil(min(ax, min(bx, cx)))), 0)
        x1 = min(int(np.floor(max(ax, max(bx, cx)))), width - 1)
        y0 = max(int(np.ceil(min(ay, min(by, cy)))), 0)
        y1 = min(int(np.floor(max(ay, max(by, cy)))), height - 1)
        label = face_labels[f]
        for y in range(y0, y1 + 1):
            for x in range(x0, x1 + 1):
                wa = ((bx - x) * (cy - y) - (by - y) * (cx - x)) * inverse_area
                wb = ((cx - x) * (ay - y) - (cy - y) * (ax - x)) * inverse_area
                wc = 1.0 - wa - wb
                if wa < 0.0 or wb < 0.0 or wc < 0.0:
                    continue
                inverse_depth = wa / za + wb / zb + wc / zc
                z = 1.0 / inverse_depth
                if z >= zbuffer[y, x]:
                    continue
                zbuffer[y, x] = z
                labels[y, x] = label
                # perspective-correct weights for the normal
                pa, pb, pc = wa / za * z, wb / zb * z, wc / zc * z
                nx = pa * normals[a, 0] + pb * normals[b, 0] + pc * normals[c, 0]
                ny = pa * normals[a, 1] + pb * normals[b, 1] + pc * normals[c, 1]
                nz = pa * normals[a, 2] + pb * normals[b, 2] + pc * normals[c, 2]
                norm = np.sqrt(nx * nx + ny * ny + nz * nz)
                lambert = 0.0
                if norm > 0.0:
                    lambert = max(0.0, (nx * light[0] + ny * light[1] + nz * light[2]) / norm)
                shade = ambient + diffuse * lambert
                for k in range(3):
                    image[y, x, k] = colours[label, k] * shade


@numba.njit(cache=True)
def _accumulate_normals(vertices, faces, normals):
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        ux, uy, uz = (vertices[b, 0] - vertices[a, 0], vertices[b, 1] - vertices[a, 1],
                      vertices[b, 2] - vertices[a, 2])
        vx, vy, vz = (vertices[c, 0] - vertices[a, 0], vertices[c, 1] - vertices[a, 1],
                      vertices[c, 2] - vertices[a, 2])
        nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        for k in (a, b, c):
            normals[k, 0] += nx
            normals[k, 1] += ny
            normals[k, 2] += nz


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (V, 3) of a triangle mesh (counter-clockwise outside)."""
    normals = np.zeros((len(vertices), 3))
    _accumulate_normals(np.ascontiguousarray(vertices, dtype=np.float64),
                        np.ascontiguousarray(faces, dtype=np.int64), normals)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


def shadow_on_floor(camera: Camera, vertices: np.ndarray, faces: np.ndarray,
                    light: np.ndarray = LIGHT) -> np.ndarray:
    """Where the body's shadow on the floor (z = 0) falls in the image (H, W) bool."""
    light = light / np.linalg.norm(light)
    on_floor = vertices - (vertices[:, 2:3] / light[2]) * light
    return rasterise(camera.project(on_floor), faces, camera.size)


def render(camera: Camera, vertices: np.ndarray, faces: np.ndarray, face_labels: np.ndarray,
           colours: np.ndarray, background: np.ndarray, normals: np.ndarray | None = None,
           shadow: bool = True, light: np.ndarray = LIGHT) -> Rendering:
    """Render a posed surface (V, 3) over a background (H, W, 3) float image in 0–1.

    ``face_labels`` (F,) index ``colours`` (P, 3) BGR; ``normals`` default to the surface's
    vertex normals.
    """
    light = np.asarray(light, dtype=np.float64) / np.linalg.norm(light)
    width, height = camera.size
    normals = vertex_normals(vertices, faces) if normals is None else normals
    image = background.astype(np.float64, copy=True)
    shade = shadow_on_floor(camera, vertices, faces, light) if shadow else \
        np.zeros((height, width), dtype=bool)
    image[shade] *= SHADOW_DARKENING
    zbuffer = np.full((height, width), np.inf)
    labels = np.full((height, width), -1, dtype=np.int16)
    _render_kernel(np.ascontiguousarray(camera.project(vertices)),
                   np.ascontiguousarray(camera.to_camera(vertices)[:, 2]),
                   np.ascontiguousarray(normals), np.ascontiguousarray(faces, dtype=np.int64),
                   np.ascontiguousarray(face_labels, dtype=np.int64),
                   np.ascontiguousarray(colours, dtype=np.float64), light, AMBIENT, DIFFUSE,
                   image, zbuffer, labels)
    image *= 255.0
    image += 0.5
    np.clip(image, 0, 255, out=image)
    mask = labels >= 0
    return Rendering(image.astype(np.uint8), mask, zbuffer.astype(np.float32), labels,
                     shade & ~mask)


# the room ----------------------------------------------------------------------------------
def _value_noise(u: np.ndarray, v: np.ndarray, rng: np.random.Generator,
                 cell: float) -> np.ndarray:
    """Smooth noise in [-1, 1] over surface coordinates (u, v) in metres, cells of ``cell``."""
    grid = rng.uniform(-1.0, 1.0, (64, 64))
    x, y = u / cell, v / cell
    i, j = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - i, y - j
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    i, j = i % 63, j % 63
    top = grid[i, j] * (1 - sx) + grid[i + 1, j] * sx
    bottom = grid[i, j + 1] * (1 - sx) + grid[i + 1, j + 1] * sx
    return top * (1 - sy) + bottom * sy


def room_background(camera: Camera, rng: np.random.Generator, centre=(0.0, 0.0),
                    half_size: float = 6.0, wall_height: float = 3.0) -> np.ndarray:
    """The empty room as the camera sees it: (H, W, 3) BGR in 0–1. A floor of 0.6 m tiles
    in two tones with a grain, walls of a light textured plaster, a darker ceiling."""
    width, height = camera.size
    ys, xs = np.mgrid[0:height, 0:width]
    origin, rays = camera.ray(np.stack([xs, ys], axis=-1).astype(float))
    cx, cy = centre
    best = np.full((height, width), np.inf)
    surface = np.zeros((height, width), dtype=np.int8)  # 0 floor, 1 wall x, 2 wall y, 3 ceiling
    with np.errstate(divide="ignore", invalid="ignore"):
        for kind, axis, level in ((0, 2, 0.0), (3, 2, wall_height),
                                  (1, 0, cx - half_size), (1, 0, cx + half_size),
                                  (2, 1, cy - half_size), (2, 1, cy + half_size)):
            t = (level - origin[axis]) / rays[..., axis]
            valid = (t > 1e-6) & (t < best)
            best = np.where(valid, t, best)
            surface = np.where(valid, kind, surface)
    best = np.where(np.isfinite(best), best, 50.0)
    hit = origin + best[..., None] * rays
    grain = _value_noise(hit[..., 0] + hit[..., 2], hit[..., 1] + hit[..., 2], rng, 0.35)
    fine = _value_noise(hit[..., 0] * 7 + hit[..., 2], hit[..., 1] * 7 + hit[..., 2], rng, 0.35)
    tiles = (np.floor(hit[..., 0] / 0.6) + np.floor(hit[..., 1] / 0.6)) % 2
    floor = np.where(tiles[..., None] > 0, (0.42, 0.47, 0.5), (0.62, 0.66, 0.68))
    wall = np.array([0.78, 0.8, 0.76]) * np.where(surface == 2, 0.92, 1.0)[..., None]
    ceiling = np.array([0.55, 0.55, 0.55])
    colour = np.where((surface == 0)[..., None], floor,
                      np.where((surface == 3)[..., None], ceiling, wall))
    colour = colour * (1 + 0.08 * grain + 0.04 * fine)[..., None]
    return np.clip(colour, 0.0, 1.0)
