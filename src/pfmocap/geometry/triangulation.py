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
