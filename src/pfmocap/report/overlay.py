"""The tracked model drawn over every camera's picture: its silhouette's outline (and the
true body's, when the session has its truth), as PNG stills or an H.264 MP4."""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from pfmocap.files import atomic_output
from pfmocap.vision.raster import rasterise

FOUND, TRUE = (0, 255, 255), (255, 200, 0)  # BGR: yellow for the result, cyan for the truth


def outline(picture: np.ndarray, silhouette: np.ndarray, colour, thickness: int = 1) -> None:
    contours, _ = cv2.findContours(silhouette.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(picture, contours, -1, colour, thickness)


def overlay_frame(session, t: int, surfaces: list[tuple[np.ndarray, np.ndarray, tuple]],
                  scale: float = 0.5) -> np.ndarray:
    """All cameras of frame ``t`` in a grid, each with the outlines of ``surfaces``
    ((vertices (V, 3), faces, BGR colour) …), scaled by ``scale``; pictures of other sizes
    sit centred in cells of the largest width and height."""
    tiles = []
    for c, camera in enumerate(session.cameras):
        picture = session.picture(t, c)
        if picture is None:  # a dropped frame
            width, height = camera.size
            picture = np.zeros((height, width, 3), np.uint8)
            cv2.putText(picture, "no picture", (10, height // 2), cv2.FONT_HERSHEY_SIMPLEX,
                        1.5, (128, 128, 128), 3)
        if picture.ndim == 2:
            picture = cv2.cvtColor(picture, cv2.COLOR_GRAY2BGR)
        picture = picture.copy()
        for vertices, faces, colour in surfaces:
            outline(picture, rasterise(camera.project(vertices), faces, camera.size), colour, 2)
        cv2.putText(picture, f"{camera.name}  frame {t}", (10, 24), cv2.FONT_HERSHEY_SIMPLEX,
                    0.7, (255, 255, 255), 2)
        tiles.append(cv2.resize(picture, None, fx=scale, fy=scale,
                                interpolation=cv2.INTER_AREA))
    columns = 2 if len(tiles) > 1 else 1
    tiles = [_centred(tile, max(t.shape[0] for t in tiles), max(t.shape[1] for t in tiles))
             for tile in tiles]  # cameras of other sizes (portrait ones) in cells of one size
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    return np.vstack(rows)


def _centred(picture: np.ndarray, height: int, width: int) -> np.ndarray:
    """``picture`` in the middle of a black (height, width) cell."""
    if picture.shape[:2] == (height, width):
        return picture
    cell = np.zeros((height, width) + picture.shape[2:], dtype=picture.dtype)
    top, left = (height - picture.shape[0]) // 2, (width - picture.shape[1]) // 2
    cell[top:top + picture.shape[0], left:left + picture.shape[1]] = picture
    return cell


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    path = Path(path)
    with atomic_output(path) as temporary:  # the temporary name keeps the .png suffix
        if not cv2.imwrite(str(temporary), image):
            raise OSError(f"could not write {path}")
    return path


def write_mp4(path: str | os.PathLike, frames: list[np.ndarray], fps: float) -> Path:
    """An H.264 MP4 (PyAV, yuv420p: what browsers and players take) of equally sized BGR
    frames; odd widths and heights are padded by a pixel, as H.264 wants them even."""
    import av

    path = Path(path)
    height, width = frames[0].shape[:2]
    even_height, even_width = height + height % 2, width + width % 2
    rate = Fraction(fps).limit_denominator(1001)
    with atomic_output(path) as temporary:  # the temporary name keeps the .mp4 suffix
        with av.open(str(temporary), mode="w") as container:
            stream = container.add_stream("libx264", rate=rate)
            stream.width, stream.height, stream.pix_fmt = even_width, even_height, "yuv420p"
            stream.options = {"crf": "20", "preset": "medium"}
            for frame in frames:
                if frame.shape[:2] != (even_height, even_width):
                    frame = cv2.copyMakeBorder(frame, 0, even_height - height, 0,
                                               even_width - width, cv2.BORDER_REPLICATE)
                for packet in stream.encode(av.VideoFrame.from_ndarray(
                        np.ascontiguousarray(frame), format="bgr24")):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
    return path
