"""Points from their pictures in several cameras: the point nearest their rays.

:func:`nearest_point` is the least-squares point of a bundle of rays (each ray's
squared perpendicular distance, weighted); :func:`triangulate` finds one point seen in
several cameras, dropping the view that disagrees most while its error at the point's
depth exceeds ``max_error``, and giving nothing when fewer than ``min_views`` agree —
as Pose2Sim's triangulation drops cameras whose reprojection error is too large, but
in metres, so that one threshold serves every resolution.
"""

from __future__ import annotations

import numpy as np

from pfmocap.errors import InputError


def nearest_point(origins: np.ndarray, directions: np.ndarray,
                  weights: np.ndarray | None = None) -> np.ndarray:
    """The point (3,) minimising Σ w_i · (distance to ray i)² over rays of ``origins``
    (R, 3) and unit ``directions`` (R, 3); at least two rays that are not parallel."""
    origins, directions = np.atleast_2d(origins), np.atleast_2d(directions)
    weights = np.ones(len(origins)) if weights is None else np.asarray(weights, dtype=float)
    projectors = np.eye(3) - directions[:, :, None] * directions[:, None, :]
    A = np.einsum("r,rij->ij", weights, projectors)
    b = np.einsum("r,rij,rj->i", weights, projectors, origins)
    if np.linalg.cond(A) > 1e12:
        raise InputError(f"{len(origins)} rays that are parallel (or fewer than two) do not "
                         "meet at a point")
    return np.linalg.solve(A, b)


def view_errors(cameras, point: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Each view's (V,) reprojection error of ``point`` in metres at its depth: the pixel
    distance to ``pixels`` (V, 2) times the depth over the focal length."""
    errors = np.empty(len(cameras))
    for v, camera in enumerate(cameras):
        depth = camera.to_camera(point[None])[0, 2]
        focal = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
        errors[v] = np.hypot(*(camera.project(point[None])[0] - pixels[v])) * depth / focal
    return errors


def triangulate(cameras, pixels: np.ndarray, weights: np.ndarray | None = None,
                min_views: int = 2, max_error: float = 0.05
                ) -> tuple[np.ndarray, np.ndarray]:
    """One point seen at ``pixels`` (V, 2) in ``cameras`` (V of them; rows of NaN: not
    seen): the point (3,) nearest the rays of the views kept, and which were kept (V,)
    bool. While the worst kept view's error (:func:`view_errors`, metres) exceeds
    ``max_error``, it is dropped. NaN (and no view kept) where fewer than ``min_views``
    views see it and agree, or the kept rays do not meet in front of them."""
    pixels = np.asarray(pixels, dtype=float)
    weights = np.ones(len(pixels)) if weights is None else np.asarray(weights, dtype=float)
    kept = np.all(np.isfinite(pixels), axis=1) & (weights > 0)
    nowhere = np.full(3, np.nan), np.zeros(len(pixels), dtype=bool)
    while kept.sum() >= max(min_views, 2):
        chosen = np.flatnonzero(kept)
        rays = [cameras[v].ray(pixels[v]) for v in chosen]
        try:
            point = nearest_point(np.array([o for o, _ in rays]),
                                  np.array([d for _, d in rays]), weights[chosen])
        except InputError:
            return nowhere
        if any(cameras[v].to_camera(point[None])[0, 2] <= 0 for v in chosen):
            return nowhere
        errors = view_errors([cameras[v] for v in chosen], point, pixels[chosen])
        if errors.max() <= max_error:
            return point, kept
        kept[chosen[int(np.argmax(errors))]] = False
    return nowhere


def triangulate_many(cameras, pixels: np.ndarray, weights: np.ndarray | None = None,
                     min_views: int = 2, max_error: float = 0.05
                     ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`triangulate` for many points at once: ``pixels`` (N, V, 2) in the V
    ``cameras`` (NaN: not seen), ``weights`` (N, V). Returns the points (N, 3) (NaN where
    fewer than ``min_views`` views agree) and the views kept (N, V) bool. Each round solves
    every point's weighted ray equations together and drops each point's worst view while
    its error exceeds ``max_error`` metres at the point's depth."""
    pixels = np.asarray(pixels, dtype=float)
    n, v = pixels.shape[:2]
    weights = np.ones((n, v)) if weights is None else np.asarray(weights, dtype=float)
    kept = np.all(np.isfinite(pixels), axis=2) & (weights > 0)
    origins = np.array([camera.centre for camera in cameras])  # (V, 3)
    directions = np.zeros((n, v, 3))
    for c, camera in enumerate(cameras):
        seen = kept[:, c]
        directions[seen, c] = camera.ray(pixels[seen, c])[1]
    focal = np.array([0.5 * (camera.K[0, 0] + camera.K[1, 1]) for camera in cameras])
    points = np.full((n, 3), np.nan)
    active = kept.sum(axis=1) >= max(min_views, 2)
    while active.any():
        w = np.where(kept, weights, 0.0)[active]
        d = directions[active]
        projectors = np.eye(3) - d[..., :, None] * d[..., None, :]  # (A, V, 3, 3)
        A = np.einsum("av,avij->aij", w, projectors)
        b = np.einsum("av,avij,vj->ai", w, projectors, origins)
        solvable = np.linalg.cond(A) < 1e12
        solved = np.full((len(A), 3), np.nan)
        solved[solvable] = np.linalg.solve(A[solvable], b[solvable][..., None])[..., 0]
        errors = np.full((len(A), v), -np.inf)
        in_front = solvable.copy()
        for c, camera in enumerate(cameras):
            local = camera.to_camera(solved)
            looking = kept[active, c]
            in_front &= ~looking | (local[:, 2] > 0)
            error = (np.linalg.norm(camera.project(solved) - pixels[active, c], axis=1)
                     * local[:, 2] / focal[c])
            errors[:, c] = np.where(looking, error, -np.inf)
        worst = np.argmax(errors, axis=1)
        agree = in_front & (errors.max(axis=1) <= max_error)
        index = np.flatnonzero(active)
        points[index[agree]] = solved[agree]
        failed = ~in_front
        kept[index[failed]] = False
        going = index[~agree & ~failed]
        kept[going, worst[~agree & ~failed]] = False
        active[index[agree | failed]] = False
        active &= kept.sum(axis=1) >= max(min_views, 2)
    kept[~np.isfinite(points[:, 0])] = False
    return points, kept
