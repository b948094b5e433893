"""Noise presets of synthetic sessions: what real cameras and segmenters do to the pictures.

* ``clean``: the rendering as it is; masks are the exact silhouettes.
* ``realistic``: image noise (σ = 2.5 grey levels) and blur (σ = 0.6 px); masks with
  a jittered boundary (a smooth random field moves it by about a pixel), 0–3 holes
  inside and 0–2 blobs beside the body (2–5 px), and the darkest part of the foot
  shadow; the calibration written for the tracker is off by 0.15° of rotation,
  5 mm of position, 0.3 % of focal length and 1 px of principal point (the truth
  and the rendering use the exact cameras).
* ``hard``: more of all (σ = 6, blur 1.0 px, 2–6 holes, 1–4 blobs, 2 px jitter,
  0.4°, 15 mm, 1 %, 3 px), and one camera drops 5 % of its frames (it repeats its
  previous picture, and the frame has no mask).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera
from pfmocap.geometry.rotations import expmap_to_matrix


@dataclass(frozen=True)
class NoisePreset:
    name: str
    image_sigma: float = 0.0  # grey levels
    blur_sigma: float = 0.0  # pixels
    jitter: float = 0.0  # boundary jitter, pixels
    holes: tuple[int, int] = (0, 0)  # how many, at least … at most
    blobs: tuple[int, int] = (0, 0)
    shadow_in_mask: bool = False
    rotation_error_deg: float = 0.0
    position_error_m: float = 0.0
    focal_error: float = 0.0  # relative
    centre_error_px: float = 0.0
    drop_rate: float = 0.0  # of one camera's frames


PRESETS = {
    "clean": NoisePreset("clean"),
    "realistic": NoisePreset("realistic", image_sigma=2.5, blur_sigma=0.6, jitter=1.0,
                             holes=(0, 3), blobs=(0, 2), shadow_in_mask=True,
                             rotation_error_deg=0.15, position_error_m=0.005, focal_error=0.003,
                             centre_error_px=1.0),
    "hard": NoisePreset("hard", image_sigma=6.0, blur_sigma=1.0, jitter=2.0, holes=(2, 6),
                        blobs=(1, 4), shadow_in_mask=True, rotation_error_deg=0.4,
                        position_error_m=0.015, focal_error=0.01, centre_error_px=3.0,
                        drop_rate=0.05),
}


def preset(name: str) -> NoisePreset:
    if name not in PRESETS:
        raise InputError(f"unknown noise preset {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]


def noisy_image(image: np.ndarray, noise: NoisePreset, rng: np.random.Generator) -> np.ndarray:
    """Blur, then additive Gaussian noise, of a uint8 image."""
    if noise.blur_sigma > 0:
        image = cv2.GaussianBlur(image, (0, 0), noise.blur_sigma)
    if noise.image_sigma > 0:
        noisy = image.astype(np.float32)
        noisy += noise.image_sigma * rng.standard_normal(image.shape, dtype=np.float32)
        image = np.clip(noisy + 0.5, 0, 255).astype(np.uint8)
    return image


def _ellipses(mask: np.ndarray, centres: np.ndarray, rng: np.random.Generator,
              value: int) -> None:
    for x, y in centres:
        axes = tuple(int(v) for v in rng.integers(2, 6, 2))
        cv2.ellipse(mask, (int(x), int(y)), axes, float(rng.uniform(0, 180)), 0, 360, value, -1)


def noisy_mask(silhouette: np.ndarray, noise: NoisePreset, rng: np.random.Generator,
               shadow: np.ndarray | None = None) -> np.ndarray:
    """A segmenter's mask of an exact silhouette (bool (H, W) → uint8 0/255)."""
    mask = silhouette.astype(np.uint8) * 255
    if noise.name == "clean" or not silhouette.any():
        return mask
    if noise.jitter > 0:  # move the boundary by a smooth random field
        field = cv2.GaussianBlur(rng.normal(0.0, 1.0, mask.shape).astype(np.float32), (0, 0), 6)
        field *= noise.jitter / (field.std() + 1e-9)
        distance_in = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
        distance_out = cv2.distanceTransform(255 - mask, cv2.DIST_L2, 3)
        signed = distance_in - distance_out  # > 0 inside
        mask = np.where(signed + field > 0, 255, 0).astype(np.uint8)
    ys, xs = np.nonzero(silhouette)
    for count, value, pool in ((rng.integers(noise.holes[0], noise.holes[1] + 1), 0, "inside"),
                               (rng.integers(noise.blobs[0], noise.blobs[1] + 1), 255, "beside")):
        if count == 0:
            continue
        if pool == "inside":
            chosen = rng.integers(0, len(xs), count)
            centres = np.stack([xs[chosen], ys[chosen]], axis=1)
        else:  # within 15 px of the body
            ring = cv2.dilate(silhouette.astype(np.uint8), np.ones((31, 31), np.uint8)) > 0
            ry, rx = np.nonzero(ring & ~silhouette)
            chosen = rng.integers(0, len(rx), count)
            centres = np.stack([rx[chosen], ry[chosen]], axis=1)
        _ellipses(mask, centres, rng, value)
    if noise.shadow_in_mask and shadow is not None:
        # a segmenter keeps the darkest shadow: the part right by the feet
        near = cv2.dilate(silhouette.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        lowest = ys.max()
        feet = np.zeros_like(silhouette)
        feet[max(lowest - 25, 0):, :] = True
        mask[shadow & near & feet] = 255
    return mask


def perturbed_camera(camera: Camera, noise: NoisePreset, rng: np.random.Generator) -> Camera:
    """The camera as a calibration with this preset's errors would give it."""
    if noise.rotation_error_deg == 0 and noise.position_error_m == 0 and noise.focal_error == 0:
        return camera
    axis = rng.normal(size=3)
    turn = expmap_to_matrix(axis / np.linalg.norm(axis) * np.radians(noise.rotation_error_deg))
    shift = rng.normal(size=3)
    shift *= noise.position_error_m / np.linalg.norm(shift)
    R = turn @ camera.R
    centre = camera.centre + shift
    K = camera.K.copy()
    K[[0, 1], [0, 1]] *= 1 + noise.focal_error * rng.choice([-1.0, 1.0])
    K[:2, 2] += rng.normal(0.0, noise.centre_error_px / np.sqrt(2), 2)
    return Camera(camera.name, camera.size, K, camera.distortion, R, -R @ centre)
