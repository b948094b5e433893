"""Edges, distance maps and pyramids of a picture (OpenCV underneath)."""

from __future__ import annotations

import cv2
import numpy as np


def grey(image: np.ndarray) -> np.ndarray:
    """A uint8 grey picture (colour pictures are BGR, as OpenCV reads them)."""
    return image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)


def gradient_magnitude(image: np.ndarray, blur_sigma: float = 1.0) -> np.ndarray:
    """|∇I| (float32) of the grey picture after a Gaussian blur (Sobel 3 × 3)."""
    g = grey(image).astype(np.float32)
    if blur_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return cv2.magnitude(gx, gy)


def canny_edges(image: np.ndarray, low: float = 40.0, high: float = 100.0,
                blur_sigma: float = 1.0) -> np.ndarray:
    """Canny's edges (bool) of the picture, after a Gaussian blur."""
    g = grey(image)
    if blur_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma)
    return cv2.Canny(g, low, high, L2gradient=True) > 0


def distance_to(mask: np.ndarray) -> np.ndarray:
    """Each pixel's Euclidean distance (float32, px) to the nearest True pixel of ``mask``
    (0 on it; a large value everywhere when the mask is empty)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        return np.full(mask.shape, np.float32(np.hypot(*mask.shape)))
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def mask_boundary(mask: np.ndarray) -> np.ndarray:
    """The pixels of the mask that touch the background (4-neighbours)."""
    mask = np.asarray(mask, dtype=np.uint8)
    cross = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))
    eroded = cv2.erode(mask, cross, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return (mask > 0) & (eroded == 0)


def pyramid(image: np.ndarray, levels: int) -> list[np.ndarray]:
    """The picture and ``levels`` − 1 halvings (cv2.pyrDown: Gaussian, then every other
    pixel), level 0 first."""
    out = [image]
    for _ in range(levels - 1):
        out.append(cv2.pyrDown(out[-1]))
    return out


def mask_pyramid(mask: np.ndarray, levels: int) -> list[np.ndarray]:
    """A mask and its halvings: a pixel of level k + 1 is set when most of its 2 × 2 block is
    (cv2.INTER_AREA, then ≥ 0.5)."""
    out = [np.asarray(mask, dtype=bool)]
    for _ in range(levels - 1):
        h, w = out[-1].shape
        small = cv2.resize(out[-1].astype(np.float32), ((w + 1) // 2, (h + 1) // 2),
                           interpolation=cv2.INTER_AREA)
        out.append(small >= 0.5)
    return out
