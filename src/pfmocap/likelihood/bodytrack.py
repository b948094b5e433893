"""PARSEC bodytrack's likelihood, as its reference implementation computes it.

* Edge map of a grey picture: the 3 × 3 gradient (weights ±1/8, ±1/4), its
  squared magnitude thresholded at 16 → 0 / 255 (border pixels 0), then a 7-tap
  separable blur (the reference's kernel below; rows, then columns, truncated to
  8 bits after each pass).
* Each conic cylinder (bottom radius b at z = 0, top radius T at z = L, cross-
  section scaled by (sx, sy)) projects as a quadrilateral: in the cylinder's
  frame (scale undone), the direction r⊥ perpendicular to the ray from the eye to
  the axis midpoint, within the cross-section plane; corners −b r⊥, −T r⊥ + L ẑ,
  T r⊥ + L ẑ, b r⊥ (points 0…3), mapped back and projected.
* Edge error: along sides 0→1 and 2→3, n + 1 samples with n = max(round(|side| / 5),
  4), each adding (255 − E)² / 255² where it falls in the picture; divided by the
  number of such samples over all parts and cameras.
* Silhouette error: rows at n₁ + 1 fractions along side 0→1 (n₁ = max(round(|side| / 10),
  4)), each row n₂ samples from side 0→1 towards side 3→2 (n₂ = max(round(|mid-line| / 10),
  4)), each adding 1 where the mask is 0; divided by the number of samples in the
  pictures.
* log p(y | x) = −(edge error + silhouette error).

A part whose quadrilateral reaches more than FAR_OUT · (width + height) pixels out (one
grazing the camera's plane; the reference would sample it for ever) counts as one behind
the camera. Pixel lookups round as the reference does, int(v + 0.5) (truncation towards
zero); sample k of a side of n steps is at start + k · (side / n).
:func:`log_likelihood_reference` is the plain version; :class:`BodytrackLikelihood` runs
a numba kernel over all particles, tested equal to it.
"""

from __future__ import annotations

import numba
import numpy as np

from pfmocap.body._kinematics_kernel import pose_frames
from pfmocap.body.primitive import PART_PLACEMENT, PrimitiveBodyModel, split_shape
from pfmocap.errors import InputError
from pfmocap.geometry.camera import CameraRig, distort_point
from pfmocap.vision.observation import Observation

#: the reference's 7-tap blur of the edge map
BLUR_KERNEL = np.array([0.12149085090552, 0.14203719483447, 0.15599734045770,
                        0.16094922760463, 0.15599734045770, 0.14203719483447,
                        0.12149085090552], dtype=np.float32)
GRADIENT_THRESHOLD = 16.0
EDGE_STEP, INSIDE_STEP_V, INSIDE_STEP_H = 5.0, 10.0, 10.0
#: a quadrilateral reaching further out than this many (width + height) is scored as a part
#: behind the camera: near the camera's plane projections explode, and so would the samples
FAR_OUT = 4.0


def bodytrack_edge_map(grey: np.ndarray) -> np.ndarray:
    """The reference's blurred, thresholded gradient map (uint8) of a grey picture."""
    g = np.asarray(grey, dtype=np.float32)
    if g.ndim != 2:
        raise InputError(f"the bodytrack edge map needs a grey picture, got shape {g.shape}")
    up, mid, down = g[:-2], g[1:-1], g[2:]
    xg = (-0.125 * up[:, :-2] + 0.125 * up[:, 2:] - 0.25 * mid[:, :-2] + 0.25 * mid[:, 2:]
          - 0.125 * down[:, :-2] + 0.125 * down[:, 2:])
    yg = (-0.125 * up[:, :-2] - 0.25 * up[:, 1:-1] - 0.125 * up[:, 2:] + 0.125 * down[:, :-2]
          + 0.25 * down[:, 1:-1] + 0.125 * down[:, 2:])
    edges = np.zeros(g.shape, dtype=np.uint8)
    edges[1:-1, 1:-1] = np.where(xg * xg + yg * yg < GRADIENT_THRESHOLD, 0, 255)
    return _separable_blur(edges)


def _separable_blur(image: np.ndarray) -> np.ndarray:
    half = len(BLUR_KERNEL) // 2
    rows = np.zeros(image.shape, dtype=np.uint8)
    source = image.astype(np.float32)
    acc = sum(BLUR_KERNEL[k] * source[:, k:source.shape[1] - 2 * half + k]
              for k in range(len(BLUR_KERNEL)))
    rows[:, half:-half] = acc.astype(np.uint8)
    out = np.zeros(image.shape, dtype=np.uint8)
    source = rows.astype(np.float32)
    acc = sum(BLUR_KERNEL[k] * source[k:source.shape[0] - 2 * half + k]
              for k in range(len(BLUR_KERNEL)))
    out[half:-half] = acc.astype(np.uint8)
    return out


def _round(v: float) -> int:
    return int(v + 0.5)  # C's truncation towards zero, as the reference


def part_geometry(model: PrimitiveBodyModel, beta: np.ndarray) -> np.ndarray:
    """(10, 5): each part's bottom radius, top radius, signed length, x-scale, y-scale."""
    parts, lengths = split_shape(model.check_shape(beta))
    out = np.empty((len(PART_PLACEMENT), 5))
    for p, ((bottom, top, sx, sy), (_, index, sign)) in enumerate(zip(parts, PART_PLACEMENT,
                                                                        strict=True)):
        out[p] = bottom, top, sign * lengths[index], sx, sy
    return out


def part_frames(model: PrimitiveBodyModel, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
    """World frames (N, 10, 4, 4) of the parts (rigid: the cross-section scale is apart)."""
    transforms, _ = model.skeleton_for(beta).forward_kinematics(np.atleast_2d(states))
    joints = [model.skeleton.joint_index(joint) for joint, _, _ in PART_PLACEMENT]
    return np.ascontiguousarray(transforms[:, joints])


def quad_corners(frame: np.ndarray, geometry: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """The four 3D corners (4, 3) of one part's quadrilateral seen from ``eye``."""
    bottom, top, length, sx, sy = geometry
    R, t = frame[:3, :3], frame[:3, 3]
    local_eye = (R.T @ (eye - t)) / np.array([sx, sy, 1.0])
    r = np.array([0.0, 0.0, length / 2]) - local_eye
    norm = np.hypot(r[0], r[1])
    across = np.array([-r[1] / norm, r[0] / norm, 0.0])
    local = np.array([-bottom * across, -top * across + (0, 0, length),
                      top * across + (0, 0, length), bottom * across])
    return (local * np.array([sx, sy, 1.0])) @ R.T + t


def log_likelihood_reference(model: PrimitiveBodyModel, beta: np.ndarray, cameras: CameraRig,
                             edge_maps: list[np.ndarray], masks: list[np.ndarray],
                             state: np.ndarray) -> float:
    """The plain, readable bodytrack likelihood of one state (see the module's docstring)."""
    frames = part_frames(model, beta, state)[0]
    geometry = part_geometry(model, beta)
    edge_error, edge_samples, inside_error, inside_samples = 0.0, 0, 0, 0
    for camera, edges, mask in zip(cameras, edge_maps, masks, strict=True):
        height, width = edges.shape
        for frame, part in zip(frames, geometry, strict=True):
            p = camera.project(quad_corners(frame, part, camera.centre))
            if not np.all(np.isfinite(p)):
                continue  # a part at or behind the camera: no samples
            if np.abs(p).max() > FAR_OUT * (width + height):
                continue  # grazing the camera's plane: scored as behind it
            ssd = 0
            for start, end in ((p[0], p[1]), (p[2], p[3])):
                side = end - start
                n = max(_round(np.hypot(*side) / EDGE_STEP), 4)
                unit = side / n
                for k in range(n + 1):
                    x, y = int(start[0] + 0.5 + k * unit[0]), int(start[1] + 0.5 + k * unit[1])
                    if 0 <= x < width and 0 <= y < height:
                        ssd += (255 - int(edges[y, x])) ** 2
                        edge_samples += 1
            edge_error += ssd / (255.0 * 255.0)
            s1, s2 = p[1] - p[0], p[2] - p[3]
            middle = (p[0] + s1 / 2) - (p[3] + s2 / 2)
            n1 = max(_round(np.hypot(*s1) / INSIDE_STEP_V), 4)
            n2 = max(_round(np.hypot(*middle) / INSIDE_STEP_H), 4)
            for i in range(n1 + 1):
                e1, e2 = p[0] + i * (s1 / n1), p[3] + i * (s2 / n1)
                across = (e2 - e1) / n2
                for j in range(n2):
                    x, y = int(e1[0] + 0.5 + j * across[0]), int(e1[1] + 0.5 + j * across[1])
                    if 0 <= x < width and 0 <= y < height:
                        inside_error += 1 - int(mask[y, x])
                        inside_samples += 1
    return -(edge_error / max(edge_samples, 1) + inside_error / max(inside_samples, 1))


#: NaN checks stay, but numba's isfinite(v) is v − v == 0, which nsz + reassoc fold to
#: True: the kernel tests with :func:`_finite` instead
_FAST_MATH = {"nsz", "arcp", "contract", "afn", "reassoc"}
#: the lookup map packs each pixel's edge gap 255 − E into the low 8 bits and the mask bit
#: above them: one 16-bit map per camera (half the cache of a 32-bit one), one load per
#: sample of either kind; the edge cost is the gap squared
EDGE_BITS, MASK_SHIFT = 0xFF, 8
#: the kernel's scratch holds one column per (camera, part) quadrilateral, q = c · 10 + p;
#: its shape is a compile-time constant, so that LLVM sees constant row strides, proves the
#: rows apart and vectorises the projection of all quadrilaterals (4 at a time)
MAX_CAMERAS = 16
QUAD_COLUMNS = MAX_CAMERAS * len(PART_PLACEMENT)
#: scratch rows: the per-quadrilateral constants (camera R, t, eye, K, distortion; the
#: part's geometry), the part's world frame, then what the projection leaves for sampling
CONSTANT_ROWS, FRAME_ROW, SAMPLING_ROW = 33, 33, 45
SCRATCH_ROWS = SAMPLING_ROW + 21


def lookup_maps(edge_maps: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """The kernel's packed uint16 maps (C, H, W) from edge maps and 0/1 masks."""
    gap = 255 - edge_maps.astype(np.uint16)
    return np.ascontiguousarray(gap | (masks.astype(np.uint16) << MASK_SHIFT))


def quad_constants(Ks: np.ndarray, dists: np.ndarray, Rs: np.ndarray, ts: np.ndarray,
                   eyes: np.ndarray, geometry: np.ndarray) -> np.ndarray:
    """(33, C · P) per quadrilateral: camera R (9), t (3), eye (3), fx, skew, cx, fy, cy,
    distortion (8), then the part's bottom, top, length, x- and y-scale."""
    n_cameras, n_parts = len(Ks), len(geometry)
    table = np.empty((CONSTANT_ROWS, n_cameras * n_parts))
    for c in range(n_cameras):
        K = Ks[c]
        camera = np.r_[Rs[c].ravel(), ts[c], eyes[c], K[0, 0], K[0, 1], K[0, 2], K[1, 1],
                       K[1, 2], dists[c]]
        table[:28, c * n_parts:(c + 1) * n_parts] = camera[:, None]
        table[28:, c * n_parts:(c + 1) * n_parts] = geometry.T
    return table


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST_MATH)
def _finite(v):
    """Neither NaN nor infinite, whatever the fast-math flags fold."""
    return not np.isnan(v) and abs(v) < np.inf


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST_MATH)
def _to_pixel(S, q, x, y, z):
    """A point in camera q's coordinates to distorted pixel coordinates (NaN at or behind);
    without branches, so that the loop over quadrilaterals vectorises."""
    inverse_z = 1.0 / z
    u, v = x * inverse_z, y * inverse_z
    ud, vd = distort_point(u, v, S[20, q], S[21, q], S[22, q], S[23, q], S[24, q], S[25, q],
                           S[26, q], S[27, q])
    behind = z <= 1e-9
    return (np.nan if behind else S[15, q] * ud + S[16, q] * vd + S[17, q],
            np.nan if behind else S[18, q] * vd + S[19, q])


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST_MATH)
def _project_quads(S, n_quads, width, height):
    """Every quadrilateral's corners and sample steps, from the frames in S's frame rows.

    The corners are linear in the part's frame: origin ∓ r·w (+ L·z), with w the world
    direction across the ray, so each needs three camera-space vectors and four
    perspective divisions. Step counts stay floats (floor = C's truncation for lengths
    ≥ 0), so that nothing here is undefined for a part behind the camera.
    Sampling rows: status (0 skip, 1 partly out of the picture, 2 inside), per edge side
    start x, y (+ 0.5), step x, y and steps; then n₁, n₂, the silhouette's side steps and
    corners 0 and 3.
    """
    F, U = FRAME_ROW, SAMPLING_ROW
    for q in range(n_quads):
        xx, xy, xz = S[F, q], S[F + 1, q], S[F + 2, q]
        yx, yy, yz = S[F + 3, q], S[F + 4, q], S[F + 5, q]
        zx, zy, zz = S[F + 6, q], S[F + 7, q], S[F + 8, q]
        ox, oy, oz = S[F + 9, q], S[F + 10, q], S[F + 11, q]
        bottom, top, length, sx, sy = S[28, q], S[29, q], S[30, q], S[31, q], S[32, q]
        dx, dy, dz = S[12, q] - ox, S[13, q] - oy, S[14, q] - oz
        ex = (xx * dx + xy * dy + xz * dz) / sx  # the eye in the unscaled section
        ey = (yx * dx + yy * dy + yz * dz) / sy
        inverse_norm = 1.0 / np.sqrt(ex * ex + ey * ey)
        wa, wb = sx * ey * inverse_norm, -sy * ex * inverse_norm
        wx, wy, wz = xx * wa + yx * wb, xy * wa + yy * wb, xz * wa + yz * wb
        lx, ly, lz = zx * length, zy * length, zz * length
        cox = S[0, q] * ox + S[1, q] * oy + S[2, q] * oz + S[9, q]
        coy = S[3, q] * ox + S[4, q] * oy + S[5, q] * oz + S[10, q]
        coz = S[6, q] * ox + S[7, q] * oy + S[8, q] * oz + S[11, q]
        cwx = S[0, q] * wx + S[1, q] * wy + S[2, q] * wz
        cwy = S[3, q] * wx + S[4, q] * wy + S[5, q] * wz
        cwz = S[6, q] * wx + S[7, q] * wy + S[8, q] * wz
        ctx = cox + S[0, q] * lx + S[1, q] * ly + S[2, q] * lz
        cty = coy + S[3, q] * lx + S[4, q] * ly + S[5, q] * lz
        ctz = coz + S[6, q] * lx + S[7, q] * ly + S[8, q] * lz
        q0x, q0y = _to_pixel(S, q, cox - bottom * cwx, coy - bottom * cwy, coz - bottom * cwz)
        q1x, q1y = _to_pixel(S, q, ctx - top * cwx, cty - top * cwy, ctz - top * cwz)
        q2x, q2y = _to_pixel(S, q, ctx + top * cwx, cty + top * cwy, ctz + top * cwz)
        q3x, q3y = _to_pixel(S, q, cox + bottom * cwx, coy + bottom * cwy, coz + bottom * cwz)
        left, right = min(min(q0x, q1x), min(q2x, q3x)), max(max(q0x, q1x), max(q2x, q3x))
        low, high = min(min(q0y, q1y), min(q2y, q3y)), max(max(q0y, q1y), max(q2y, q3y))
        finite = _finite(q0x + q0y + q1x + q1y + q2x + q2y + q3x + q3y)
        # grazing the camera's plane: scored as behind it
        near = max(max(-left, right), max(-low, high)) <= FAR_OUT * (width + height)
        inside = left >= 0.0 and right < width - 1.0 and low >= 0.0 and high < height - 1.0
        S[U, q] = (2.0 if inside else 1.0) if (finite and near) else 0.0
        vx, vy = q1x - q0x, q1y - q0y
        steps = max(np.floor(np.sqrt(vx * vx + vy * vy) / EDGE_STEP + 0.5), 4.0)
        S[U + 1, q], S[U + 2, q] = q0x + 0.5, q0y + 0.5
        S[U + 3, q], S[U + 4, q], S[U + 5, q] = vx / steps, vy / steps, steps
        vx, vy = q3x - q2x, q3y - q2y
        steps = max(np.floor(np.sqrt(vx * vx + vy * vy) / EDGE_STEP + 0.5), 4.0)
        S[U + 6, q], S[U + 7, q] = q2x + 0.5, q2y + 0.5
        S[U + 8, q], S[U + 9, q], S[U + 10, q] = vx / steps, vy / steps, steps
        s1x, s1y = q1x - q0x, q1y - q0y
        s2x, s2y = q2x - q3x, q2y - q3y
        mx = (q0x + s1x / 2) - (q3x + s2x / 2)
        my = (q0y + s1y / 2) - (q3y + s2y / 2)
        n1 = max(np.floor(np.sqrt(s1x * s1x + s1y * s1y) / INSIDE_STEP_V + 0.5), 4.0)
        n2 = max(np.floor(np.sqrt(mx * mx + my * my) / INSIDE_STEP_H + 0.5), 4.0)
        S[U + 11, q], S[U + 12, q] = n1, n2
        S[U + 13, q], S[U + 14, q] = s1x / n1, s1y / n1
        S[U + 15, q], S[U + 16, q] = s2x / n1, s2y / n1
        S[U + 17, q], S[U + 18, q], S[U + 19, q], S[U + 20, q] = q0x, q0y, q3x, q3y


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST_MATH)
def _edge_samples(lookup, S, q, inside_image, width, height):
    """Along quadrilateral ``q``'s two long sides: the squared edge distances summed, and
    the samples taken (those inside the picture; every one where ``inside_image``)."""
    ssd, samples = np.int64(0), np.int64(0)
    for side in range(2):
        r = SAMPLING_ROW + 1 + 5 * side
        x0, y0, ux, uy = S[r, q], S[r + 1, q], S[r + 2, q], S[r + 3, q]
        steps = int(S[r + 4, q])
        if inside_image:  # no bounds to test
            for k in range(steps + 1):
                gap = np.int64(lookup[int(y0 + k * uy), int(x0 + k * ux)] & EDGE_BITS)
                ssd += gap * gap
            samples += steps + 1
            continue
        for k in range(steps + 1):
            x = int(x0 + k * ux)
            y = int(y0 + k * uy)
            if 0 <= x < width and 0 <= y < height:
                gap = np.int64(lookup[y, x] & EDGE_BITS)
                ssd += gap * gap
                samples += 1
    return ssd, samples


@numba.njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST_MATH)
def _mask_samples(lookup, S, q, inside_image, width, height):
    """Over quadrilateral ``q``'s sampling grid: the samples on the mask, and the samples
    taken (those inside the picture; every one where ``inside_image``)."""
    U = SAMPLING_ROW
    n1, n2 = int(S[U + 11, q]), int(S[U + 12, q])
    a1x, a1y, a2x, a2y = S[U + 13, q], S[U + 14, q], S[U + 15, q], S[U + 16, q]
    q0x, q0y, q3x, q3y = S[U + 17, q], S[U + 18, q], S[U + 19, q], S[U + 20, q]
    covered, samples = np.int64(0), np.int64(0)
    for i in range(n1 + 1):
        e1x, e1y = q0x + i * a1x, q0y + i * a1y
        e2x, e2y = q3x + i * a2x, q3y + i * a2y
        dx, dy = (e2x - e1x) / n2, (e2y - e1y) / n2
        e1x, e1y = e1x + 0.5, e1y + 0.5
        if inside_image:
            for k in range(n2):
                covered += lookup[int(e1y + k * dy), int(e1x + k * dx)] >> MASK_SHIFT
            samples += n2
        else:
            for k in range(n2):
                x = int(e1x + k * dx)
                y = int(e1y + k * dy)
                if 0 <= x < width and 0 <= y < height:
                    samples += 1
                    covered += lookup[y, x] >> MASK_SHIFT
    return covered, samples


@numba.njit(cache=True, error_model="numpy", fastmath=_FAST_MATH)
def _bodytrack_kernel(states, kinematics, part_joints, constants, maps, out, first=0, last=-1):
    """Scores of particles first … last − 1 (all by default) into ``out``.

    Particle by particle: the forward kinematics (``kinematics``: the skeleton's kernel
    tables) into a scratch that stays in the cache, the part frames copied into one
    column per quadrilateral, all quadrilaterals projected in one vectorised loop, then
    camera by camera, part by part (the reference's summation order) the samples.
    Per particle over all cameras, the four maps' regions round the body stay in the
    cache (5 % faster than camera by camera, which reread every particle's frames).
    """
    n_cameras, height, width = maps.shape
    n_parts = part_joints.shape[0]
    n_quads = n_cameras * n_parts
    last = states.shape[0] if last < 0 else last
    (parents, offsets, kinds, starts, orders, factor_dofs, factor_signs, n_factors,
     hinge_axes, rest, has_rest) = kinematics
    rotations = np.empty((parents.size, 3, 3))
    origins = np.empty((parents.size, 3))
    scratch_a, scratch_b = np.empty((3, 3)), np.empty((3, 3))
    S = np.empty((SCRATCH_ROWS, QUAD_COLUMNS))
    S[:CONSTANT_ROWS, :n_quads] = constants
    F, U = FRAME_ROW, SAMPLING_ROW
    for n in range(first, last):
        pose_frames(states[n], parents, offsets, kinds, starts, orders, factor_dofs,
                    factor_signs, n_factors, hinge_axes, rest, has_rest, rotations, origins,
                    scratch_a, scratch_b)
        for p in range(n_parts):
            j = part_joints[p]
            for c in range(n_cameras):
                q = c * n_parts + p
                for a in range(3):
                    S[F + a, q] = rotations[j, a, 0]
                    S[F + 3 + a, q] = rotations[j, a, 1]
                    S[F + 6 + a, q] = rotations[j, a, 2]
                    S[F + 9 + a, q] = origins[j, a]
        _project_quads(S, n_quads, width, height)
        edge_error, inside_error = 0.0, np.int64(0)
        edge_samples, inside_samples = np.int64(0), np.int64(0)
        for c in range(n_cameras):
            lookup = maps[c]
            for p in range(n_parts):
                q = c * n_parts + p
                status = S[U, q]
                if status == 0.0:
                    continue  # a part at or behind the camera: no samples
                inside_image = status == 2.0
                ssd, samples = _edge_samples(lookup, S, q, inside_image, width, height)
                edge_error += ssd / (255.0 * 255.0)
                edge_samples += samples
                covered, samples = _mask_samples(lookup, S, q, inside_image, width, height)
                inside_samples += samples
                inside_error += samples - covered
        out[n] = -(edge_error / max(edge_samples, 1) + inside_error / max(inside_samples, 1))


@numba.njit(cache=True, parallel=True)
def _bodytrack_parallel(states, kinematics, part_joints, constants, maps, out, n_chunks):
    """The kernel over ``n_chunks`` blocks of particles in parallel."""
    n = states.shape[0]
    for chunk in numba.prange(n_chunks):
        _bodytrack_kernel(states, kinematics, part_joints, constants, maps, out,
                          chunk * n // n_chunks, (chunk + 1) * n // n_chunks)


PARALLEL_FROM = 512  # particles: fewer are scored on one thread


class BodytrackLikelihood:
    """The bodytrack likelihood of many states at once (a numba kernel over particles)."""

    kind = "bodytrack"

    def __init__(self, model: PrimitiveBodyModel, beta: np.ndarray, cameras: CameraRig) -> None:
        if not isinstance(model, PrimitiveBodyModel):
            raise InputError("the bodytrack likelihood needs the bodytrack primitive model")
        self.model, self.beta, self.cameras = model, model.check_shape(beta), cameras
        self.geometry = part_geometry(model, self.beta)
        self._skeleton = model.skeleton_for(self.beta)
        self._part_joints = np.array([model.skeleton.joint_index(joint)
                                      for joint, _, _ in PART_PLACEMENT])
        if len(cameras) > MAX_CAMERAS:
            raise InputError(f"the bodytrack likelihood takes at most {MAX_CAMERAS} cameras, "
                             f"got {len(cameras)}")
        Ks, dists, Rs, ts, eyes = CameraRig(cameras).arrays()
        self._constants = quad_constants(Ks, dists, Rs, ts, eyes, self.geometry)

    level = 0  # bodytrack's likelihood compares at full resolution only

    @property
    def skeleton(self):
        return self._skeleton

    def at_level(self, level: int) -> BodytrackLikelihood:
        """Itself: bodytrack's likelihood has one resolution."""
        return self

    def maps(self, observation: Observation) -> tuple[np.ndarray, np.ndarray]:
        """The frame's edge maps and 0/1 masks (C, H, W), computed once per observation."""
        return self._maps(observation)[:2]

    def _maps(self, observation: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Edge maps, masks and the kernel's packed lookup maps, cached in the observation."""
        if any(m is None for m in observation.masks):
            missing = [self.cameras[c].name for c, m in enumerate(observation.masks) if m is None]
            raise InputError(f"the bodytrack likelihood needs a mask in every camera; frame "
                             f"{observation.t} has none for {', '.join(missing)}")

        sizes = {image.shape[:2] for image in observation.images}
        if len(sizes) > 1:
            raise InputError("the bodytrack likelihood needs cameras of one frame size (as "
                             "PARSEC's); these have " + ", ".join(
                                 f"{self.cameras[c].name} {i.shape[1]}×{i.shape[0]}"
                                 for c, i in enumerate(observation.images))
                             + ": use the silhouette+edge likelihood")

        def stack():
            edges = np.stack([bodytrack_edge_map(image) for image in observation.images])
            masks = np.stack([m.astype(np.uint8) for m in observation.masks])
            return edges, masks, lookup_maps(edges, masks)

        return observation.derived("bodytrack maps", -1, stack)

    def log_likelihood(self, states: np.ndarray, observation: Observation) -> np.ndarray:
        """log p(y | x) (N,) of states (N, 31)."""
        lookup = self._maps(observation)[2]
        states = self._skeleton.checked_states(states)
        out = np.empty(len(states))
        arguments = (states, self._skeleton.kernel_tables, self._part_joints, self._constants,
                     lookup, out)
        threads = numba.get_num_threads()
        if threads > 1 and len(states) >= PARALLEL_FROM:
            _bodytrack_parallel(*arguments, threads)
        else:
            _bodytrack_kernel(*arguments, 0, len(states))  # omitted ones dispatch slowly
        return out
