"""A printed checkerboard or ChArUco board rendered through a camera, for testing
calibration.

Each pixel is supersampled: every sample's ray (the camera's exact model, distortion
included, undistorted once per camera) is cut with the board's plane and takes the colour
of the board there — a checkerboard's squares worked out exactly, a ChArUco board's
looked up in OpenCV's own drawing of it — so straight edges bend as the lens bends them
and the corners are where the camera model puts them, to a small fraction of a pixel.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from pfmocap.calibrate.boards import Board, CharucoBoard
from pfmocap.geometry.camera import Camera

DARK, LIGHT, BACK = 0.08, 0.92, 0.35
TEXTURE_PIXELS = 64  # pixels a square of a ChArUco board's drawing


@lru_cache(maxsize=16)
def _rays(size: tuple[int, int], K: bytes, distortion: bytes, supersample: int) -> np.ndarray:
    """Undistorted normalised coordinates (H·s, W·s, 2) of every sample of an image."""
    width, height = size
    camera = Camera("rays", size, np.frombuffer(K).reshape(3, 3),
                    np.frombuffer(distortion))
    offsets = (np.arange(supersample) + 0.5) / supersample - 0.5
    u = (np.arange(width)[:, None] + offsets).ravel()
    v = (np.arange(height)[:, None] + offsets).ravel()
    grid = np.stack(np.meshgrid(u, v), axis=-1)
    return camera.normalised(grid).astype(np.float32)


def board_pose(rotation: np.ndarray, translation: Sequence[float]) -> np.ndarray:
    """The board → world transform (4×4) of a rotation (board axes as columns) and the
    world position of the board's first corner."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, translation
    return T


def _extent(board: Board, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The printed sheet's corners (x, y) in the board frame, metres: its squares and a white
    border ``margin`` squares wide."""
    s = board.square
    if isinstance(board, CharucoBoard):  # corners' frame: the sheet's corner at the origin
        return (np.full(2, -margin * s),
                np.array([board.squares_x + margin, board.squares_y + margin]) * s)
    return (np.full(2, -(1 + margin) * s),
            np.array([board.cols + margin, board.rows + margin]) * s)


@lru_cache(maxsize=8)
def _texture(board: CharucoBoard) -> np.ndarray:
    """OpenCV's drawing of a ChArUco board, grey 0–1, TEXTURE_PIXELS a square."""
    return board.image(TEXTURE_PIXELS).astype(np.float32) / 255


def _board_levels(rays: np.ndarray, R: np.ndarray, origin: np.ndarray, board: Board,
                  margin: float, background: float) -> np.ndarray:
    """The grey level (0–1) each ray sees: the board (in camera frame R, origin) or not."""
    normal = R[:, 2]
    offset = float(normal @ origin)
    facing = offset > 0  # the camera is on the printed side (the board's z points away)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = offset / (rays[..., 0] * np.float32(normal[0])
                          + rays[..., 1] * np.float32(normal[1]) + np.float32(normal[2]))
        px = rays[..., 0] * depth - np.float32(origin[0])
        py = rays[..., 1] * depth - np.float32(origin[1])
        pz = depth - np.float32(origin[2])
        local = [px * np.float32(R[0, k]) + py * np.float32(R[1, k]) + pz * np.float32(R[2, k])
                 for k in (0, 1)]
    low, high = _extent(board, margin)
    on_board = ((depth > 0) & (local[0] >= low[0]) & (local[0] <= high[0])
                & (local[1] >= low[1]) & (local[1] <= high[1]))
    level = np.full(rays.shape[:2], background, dtype=np.float32)
    if not facing:
        level[on_board] = BACK
        return level
    level[on_board] = LIGHT
    s = board.square
    if isinstance(board, CharucoBoard):
        texture = _texture(board)
        column = np.floor(local[0] / np.float32(s) * TEXTURE_PIXELS)
        row = np.floor(local[1] / np.float32(s) * TEXTURE_PIXELS)
        printed = (on_board & (column >= 0) & (column < texture.shape[1]) & (row >= 0)
                   & (row < texture.shape[0]))
        shade = texture[row[printed].astype(int), column[printed].astype(int)]
        level[printed] = DARK + (LIGHT - DARK) * shade
        return level
    local_x, local_y = local[0] / np.float32(s), local[1] / np.float32(s)
    a, b = np.floor(local_y) + 1, np.floor(local_x) + 1
    dark = (a >= 0) & (a <= board.rows) & (b >= 0) & (b <= board.cols) & ((a + b) % 2 == 0)
    level[on_board & dark] = DARK
    return level


def render_board(camera: Camera, board: Board, pose: np.ndarray, supersample: int = 3,
                 margin: float = 1.0, background: float = 0.5, noise: float = 0.0,
                 rng: np.random.Generator | None = None) -> np.ndarray:
    """A grey uint8 image (H, W) of ``board`` at ``pose`` (board → world, 4×4) as
    ``camera`` sees it: its squares, a white border ``margin`` squares wide, a plain
    ``background``, and Gaussian noise of ``noise`` grey levels."""
    width, height = camera.size
    rays = _rays(camera.size, camera.K.tobytes(), camera.distortion.tobytes(), supersample)
    to_camera = np.eye(4)
    to_camera[:3, :3], to_camera[:3, 3] = camera.R, camera.t
    board_in_camera = to_camera @ pose
    R, origin = board_in_camera[:3, :3], board_in_camera[:3, 3]
    low, high = _extent(board, margin)
    x0, y0, x1, y1 = 0, 0, width, height
    edge = np.linspace(0.0, 1.0, 64)[:, None]
    outline = np.concatenate([np.c_[low[0] + edge * (high[0] - low[0]), np.full_like(edge, y)]
                              for y in (low[1], high[1])]
                             + [np.c_[np.full_like(edge, x), low[1] + edge * (high[1] - low[1])]
                                for x in (low[0], high[0])])
    pixels = camera.project(np.c_[outline, np.zeros(len(outline))] @ pose[:3, :3].T
                            + pose[:3, 3])
    if np.all(np.isfinite(pixels)):
        x0, y0 = np.clip(np.floor(pixels.min(axis=0)).astype(int) - 2, 0, (width, height))
        x1, y1 = np.clip(np.ceil(pixels.max(axis=0)).astype(int) + 3, 0, (width, height))
    level = np.full((height * supersample, width * supersample), background, dtype=np.float32)
    if x1 > x0 and y1 > y0:
        window = (slice(y0 * supersample, y1 * supersample),
                  slice(x0 * supersample, x1 * supersample))
        level[window] = _board_levels(rays[window], R, origin, board, margin, background)
    image = level.reshape(height, supersample, width, supersample).mean(axis=(1, 3)) * 255
    if noise > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        image = image + rng.normal(0.0, noise, image.shape)
    return np.clip(np.round(image), 0, 255).astype(np.uint8)


def floor_pose(board: Board, corner: Sequence[float] = (0.0, 0.0),
               yaw: float = 0.0, height: float = 0.0) -> np.ndarray:
    """The pose of a board lying printed side up on the floor, its first corner at
    ``corner`` (x, y), its rows ``yaw`` radians from +x, ``height`` metres above z = 0."""
    c, s = np.cos(yaw), np.sin(yaw)
    x = np.array([c, s, 0.0])
    z = np.array([0.0, 0.0, -1.0])  # the board's z points into it: down
    return board_pose(np.stack([x, np.cross(z, x), z], axis=1), (*corner, height))


def random_board_poses(board: Board, n: int, rng: np.random.Generator,
                       n_floor: int = 3, centre: Sequence[float] = (0.0, 0.0),
                       spread: float = 0.6, heights: tuple[float, float] = (0.5, 1.5),
                       max_tilt_deg: float = 60.0) -> list[np.ndarray]:
    """``n`` board poses (board → world) round ``centre`` as someone waving a board would
    hold it: the first on the floor with its first corner at the origin, ``n_floor − 1``
    more on the floor, the rest held up facing a random direction, tilted up to
    ``max_tilt_deg`` towards the sky and turned in their plane."""
    middle = board.object_points.mean(axis=0)  # the middle of its corners
    poses = [floor_pose(board)]
    for _ in range(min(n_floor, n) - 1):
        yaw = rng.uniform(-np.pi, np.pi)
        pose = floor_pose(board, (0.0, 0.0), yaw)
        where = np.asarray(centre) + rng.uniform(-spread, spread, 2)
        pose[:3, 3] = np.r_[where, 0.0] - pose[:3, :3] @ middle
        poses.append(pose)
    while len(poses) < n:
        azimuth = rng.uniform(-np.pi, np.pi)
        elevation = np.radians(rng.uniform(0.0, max_tilt_deg))
        front = np.array([np.cos(elevation) * np.cos(azimuth),
                          np.cos(elevation) * np.sin(azimuth), np.sin(elevation)])
        z = -front
        side = np.cross([0.0, 0.0, 1.0], z)
        side /= np.linalg.norm(side)
        roll = rng.uniform(-np.pi / 4, np.pi / 4)
        x = np.cos(roll) * side + np.sin(roll) * np.cross(z, side)
        R = np.stack([x, np.cross(z, x), z], axis=1)
        where = np.r_[np.asarray(centre) + rng.uniform(-spread, spread, 2),
                      rng.uniform(*heights)]
        poses.append(board_pose(R, where - R @ middle))
    return poses


def write_board_images(cameras: Sequence[Camera], board: Board,
                       poses: Sequence[np.ndarray], out, supersample: int = 3,
                       noise: float = 1.0, seed: int = 0) -> dict[str, object]:
    """Render every pose through every camera into ``out/<camera>/NNNN.png``, synchronised
    by file name; returns camera name → its folder."""
    from pathlib import Path

    import cv2

    rng = np.random.default_rng(seed)
    out = Path(out)
    folders = {}
    for camera in cameras:
        folder = out / camera.name
        folder.mkdir(parents=True, exist_ok=True)
        for k, pose in enumerate(poses):
            image = render_board(camera, board, pose, supersample, noise=noise, rng=rng)
            cv2.imwrite(str(folder / f"{k:04d}.png"), image)
        folders[camera.name] = folder
    return folders
