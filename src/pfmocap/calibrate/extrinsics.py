"""Cameras' poses from a board seen by several of them at the same instants.

Each camera's view of the board gives the board's pose in that camera (solvePnP); two
cameras that saw the board together give their relative pose, and these are chained over
a spanning tree of the camera pairs that shared the most views. A bundle adjustment then
refines every camera's pose (and optionally its intrinsics) and every board pose together
(scipy's least_squares with a sparse Jacobian and a robust loss). The world frame is
then put on the floor under a board laid flat (z up, metres), or on one camera.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, minimum_spanning_tree
from scipy.spatial.transform import Rotation

from pfmocap.calibrate.boards import Board, Detection
from pfmocap.errors import CalibrationError, InputError
from pfmocap.geometry.camera import Camera, distortion

#: which of OpenCV's 8 distortion coefficients each lens model lets the adjustment move
FREE_DISTORTION = {"none": [], "radial": [0, 1], "standard": [0, 1, 2, 3],
                   "full": [0, 1, 2, 3, 4], "rational": list(range(8))}


def transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The 4×4 rigid transform of a rotation and a translation."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, np.reshape(t, 3)
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """The inverse of a 4×4 rigid transform."""
    return transform(T[:3, :3].T, -T[:3, :3].T @ T[:3, 3])


def board_pose(detection: Detection, board: Board, camera: Camera) -> tuple[np.ndarray, float]:
    """The board → camera transform (4×4) of one view (planar PnP, then Levenberg–Marquardt)
    and its reprojection RMS in pixels."""
    obj = board.object_points[detection.ids].astype(np.float64)
    img = detection.corners.astype(np.float64)
    ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, camera.distortion,
                                  flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        ok, rvec, tvec = cv2.solvePnP(obj, img, camera.K, camera.distortion)
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, camera.K, camera.distortion, rvec, tvec)
    projected, _ = cv2.projectPoints(obj, rvec, tvec, camera.K, camera.distortion)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - img) ** 2, axis=1))))
    return transform(cv2.Rodrigues(rvec)[0], tvec), rms


def shared_views(views: Mapping[str, Mapping[int, object]], names: Sequence[str]) -> np.ndarray:
    """How many frames each pair of cameras saw the board in together, (C, C)."""
    frames = [set(views[n]) for n in names]
    return np.array([[len(a & b) if i != j else 0 for j, b in enumerate(frames)]
                     for i, a in enumerate(frames)])


def chain_poses(poses: Mapping[str, Mapping[int, np.ndarray]], names: Sequence[str],
                reference: str) -> dict[str, np.ndarray]:
    """Every camera's pose (reference camera → camera, 4×4) chained from pairwise relative
    poses over the spanning tree of camera pairs with the most shared views."""
    shared = shared_views(poses, names)
    n_components, labels = connected_components(csr_matrix(shared > 0), directed=False)
    index = {n: i for i, n in enumerate(names)}
    root = index[reference]
    if n_components > 1:
        alone = [n for n in names if labels[index[n]] != labels[root]]
        counts = ", ".join(f"{n}: {len(poses[n])} views, {int(shared[index[n]].sum())} shared"
                           for n in alone)
        raise CalibrationError(
            f"cameras {alone} never saw the board at the same instant as {reference!r}'s group "
            f"({counts}); the extrinsic images need frames where each camera sees the board "
            f"together with another camera linked to the rest")
    weights = np.where(shared > 0, 1.0 / np.maximum(shared, 1), 0.0)
    tree = minimum_spanning_tree(csr_matrix(weights))
    tree = tree + tree.T
    order, predecessors = breadth_first_order(tree, root, directed=False)
    world = {reference: np.eye(4)}
    for node in order[1:]:
        child, parent = names[node], names[predecessors[node]]
        common = sorted(set(poses[child]) & set(poses[parent]))
        relative = [poses[child][f] @ invert(poses[parent][f]) for f in common]
        rotation = Rotation.from_matrix(np.array([T[:3, :3] for T in relative])).mean()
        translation = np.median(np.array([T[:3, 3] for T in relative]), axis=0)
        world[child] = transform(rotation.as_matrix(), translation) @ world[parent]
    return world


@dataclass
class ExtrinsicCalibration:
    """The cameras after the bundle adjustment, each one's reprojection RMS (px) and number
    of board views, the board's pose (board → world, 4×4) in each frame used, the camera
    pairs' shared views and the (camera, frame, RMS px) views rejected as outliers."""

    cameras: list[Camera]
    rms: dict[str, float]
    n_views: dict[str, int]
    board_poses: dict[int, np.ndarray]
    shared: np.ndarray
    rejected: list[tuple[str, int, float]] = field(default_factory=list)


class _Problem:
    """The bundle adjustment's parameter layout, residuals and Jacobian sparsity."""

    def __init__(self, cameras: list[Camera], fixed: int, frames: list[int],
                 observations: list[tuple[int, int, Detection]], board: Board,
                 free_distortion: list[int] | None) -> None:
        self.cameras, self.fixed, self.frames = cameras, fixed, frames
        self.free = free_distortion
        self.C, self.F = len(cameras), len(frames)
        self.moving = [c for c in range(self.C) if c != fixed]
        self.n_intrinsic = 0 if free_distortion is None else 4 + len(free_distortion)
        cams, frms, pts, uv = [], [], [], []
        for c, f, detection in observations:
            cams.append(np.full(len(detection), c))
            frms.append(np.full(len(detection), f))
            pts.append(detection.ids)
            uv.append(detection.corners)
        self.cam, self.frame = np.concatenate(cams), np.concatenate(frms)
        self.points = board.object_points[np.concatenate(pts)]
        self.uv = np.concatenate(uv)
        self.K = np.array([c.K for c in cameras])
        self.dist = np.array([c.distortion for c in cameras])
        self.camera_offset = 0
        self.intrinsic_offset = 6 * len(self.moving)
        self.frame_offset = self.intrinsic_offset + self.n_intrinsic * self.C

    def pack(self, camera_poses: list[np.ndarray], board_poses: list[np.ndarray]) -> np.ndarray:
        x = [np.r_[Rotation.from_matrix(camera_poses[c][:3, :3]).as_rotvec(),
                   camera_poses[c][:3, 3]] for c in self.moving]
        if self.n_intrinsic:
            for c in range(self.C):
                K = self.K[c]
                x.append(np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], self.dist[c][self.free]])
        x += [np.r_[Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]] for T in board_poses]
        return np.concatenate(x)

    def unpack(self, x: np.ndarray):
        rvec, tvec = np.zeros((self.C, 3)), np.zeros((self.C, 3))
        fixed = self.cameras[self.fixed]
        rvec[self.fixed] = Rotation.from_matrix(fixed.R).as_rotvec()
        tvec[self.fixed] = fixed.t
        moving = x[:self.intrinsic_offset].reshape(-1, 6)
        rvec[self.moving], tvec[self.moving] = moving[:, :3], moving[:, 3:]
        intrinsics = np.stack([self.K[:, 0, 0], self.K[:, 1, 1], self.K[:, 0, 2],
                               self.K[:, 1, 2]], axis=1)
        dist = self.dist.copy()
        if self.n_intrinsic:
            block = x[self.intrinsic_offset:self.frame_offset].reshape(self.C, self.n_intrinsic)
            intrinsics = block[:, :4]
            dist[:, self.free] = block[:, 4:]
        frames = x[self.frame_offset:].reshape(self.F, 6)
        return rvec, tvec, intrinsics, dist, frames[:, :3], frames[:, 3:]

    def residuals(self, x: np.ndarray) -> np.ndarray:
        rvec, tvec, intrinsics, dist, frame_r, frame_t = self.unpack(x)
        Rf = Rotation.from_rotvec(frame_r).as_matrix()
        Rc = Rotation.from_rotvec(rvec).as_matrix()
        world = np.einsum("nij,nj->ni", Rf[self.frame], self.points) + frame_t[self.frame]
        local = np.einsum("nij,nj->ni", Rc[self.cam], world) + tvec[self.cam]
        z = np.where(local[:, 2] > 1e-6, local[:, 2], 1e-6)
        xd, yd = distortion(local[:, 0] / z, local[:, 1] / z, *dist[self.cam].T)
        k = intrinsics[self.cam]
        u = k[:, 0] * xd + self.K[self.cam, 0, 1] * yd + k[:, 2]
        v = k[:, 1] * yd + k[:, 3]
        return (np.stack([u, v], axis=1) - self.uv).ravel()

    def sparsity(self) -> coo_matrix:
        rows, cols = [], []
        n = len(self.cam)
        obs = np.arange(n)
        column_of = np.full(self.C, -1)
        column_of[self.moving] = np.arange(len(self.moving))
        blocks = []
        moving = column_of[self.cam] >= 0
        blocks.append((obs[moving], self.camera_offset + 6 * column_of[self.cam][moving], 6))
        if self.n_intrinsic:
            blocks.append((obs, self.intrinsic_offset + self.n_intrinsic * self.cam,
                           self.n_intrinsic))
        blocks.append((obs, self.frame_offset + 6 * self.frame, 6))
        for which, start, width in blocks:
            for axis in (0, 1):
                for k in range(width):
                    rows.append(2 * which + axis)
                    cols.append(start + k)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        return coo_matrix((np.ones(rows.size), (rows, cols)),
                          shape=(2 * n, self.frame_offset + 6 * self.F))

    def cameras_of(self, x: np.ndarray) -> list[Camera]:
        rvec, tvec, intrinsics, dist, _, _ = self.unpack(x)
        cameras = []
        for c, camera in enumerate(self.cameras):
            K = camera.K.copy()
            K[0, 0], K[1, 1], K[0, 2], K[1, 2] = intrinsics[c]
            n = camera.distortion.size if dist[c][5:].any() or camera.distortion[5:].any() else 5
            cameras.append(Camera(camera.name, camera.size, K, dist[c][:n],
                                  Rotation.from_rotvec(rvec[c]).as_matrix(), tvec[c]))
        return cameras

    def board_poses_of(self, x: np.ndarray) -> list[np.ndarray]:
        *_, frame_r, frame_t = self.unpack(x)
        return [transform(R, t) for R, t in
                zip(Rotation.from_rotvec(frame_r).as_matrix(), frame_t, strict=True)]


def floor_frame_transform(board_pose: np.ndarray, camera_centres: np.ndarray,
                          board_height: float = 0.0) -> np.ndarray:
    """The world → current frame transform that puts a board lying flat on the floor at
    z = ``board_height`` (its first corner above the origin, x along its rows, z up towards
    the cameras that saw it); ``board_pose`` is board → current frame."""
    centres_on_board = (invert(board_pose) @ np.c_[camera_centres, np.ones(len(camera_centres))].T)
    up = 1.0 if np.median(centres_on_board[2]) > 0 else -1.0
    x, z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, up])
    world_to_board = transform(np.stack([x, np.cross(z, x), z], axis=1),
                               -board_height * z)
    return board_pose @ world_to_board


def calibrate_extrinsics(detections: Mapping[str, Mapping[int, Detection]],
                         intrinsics: Mapping[str, Camera], board: Board,
                         floor_frame: int | None = None, origin_camera: str | None = None,
                         board_height: float = 0.0, refine_intrinsics: str | None = None,
                         loss: str = "linear", loss_scale: float = 1.0,
                         max_view_error: float = 10.0, outlier_factor: float = 4.0,
                         max_evaluations: int = 30) -> ExtrinsicCalibration:
    """Every camera's pose from synchronised board detections (camera → frame → detection)
    and its intrinsics: chained pairwise poses, then a bundle adjustment over all cameras and
    board poses (and intrinsics, with ``refine_intrinsics`` one of the lens models of
    :data:`FREE_DISTORTION`). The world is on the floor under the board of ``floor_frame``,
    else the frame of ``origin_camera`` (default: the first camera). Views whose own PnP
    RMS exceeds ``max_view_error`` px are dropped, and after each adjustment those whose RMS
    exceeds ``outlier_factor`` × the median view's (and 1 px), until none does."""
    names = list(intrinsics)
    if len(names) < 2:
        raise InputError("extrinsic calibration needs at least two cameras")
    missing = [n for n in names if n not in detections]
    if missing:
        raise InputError(f"no extrinsic images for cameras {missing}")
    if refine_intrinsics is not None and refine_intrinsics not in FREE_DISTORTION:
        raise InputError(f"unknown lens model {refine_intrinsics!r}; choose one of "
                         f"{', '.join(FREE_DISTORTION)}")
    poses, errors = _board_poses(detections, intrinsics, board, max_view_error)
    counts = {n: len(poses[n]) for n in names}
    shared = shared_views(poses, names)
    lonely = [n for i, n in enumerate(names) if shared[i].sum() == 0]
    if lonely:
        raise CalibrationError(
            "the board was seen at the same instant as another camera by no view of "
            f"{lonely} (boards found per camera: "
            f"{', '.join(f'{n}: {c}' for n, c in counts.items())}); extrinsics need frames "
            "where two or more cameras see the whole board at once")
    reference = origin_camera if origin_camera is not None else names[0]
    if reference not in names:
        raise InputError(f"no camera named {reference!r}; the cameras are {names}")
    chained = chain_poses(poses, names, reference)
    frames = sorted({f for n in names for f in poses[n]
                     if sum(f in poses[m] for m in names) >= 2})
    if floor_frame is not None and floor_frame not in frames:
        seen = [n for n in names if floor_frame in poses[n]]
        raise CalibrationError(f"the floor board of frame {floor_frame} was found by "
                               f"{len(seen)} camera(s) {seen}; setting the floor needs it in "
                               f"two or more")
    board_poses = []
    for f in frames:
        best = min((n for n in names if f in poses[n]), key=lambda n: errors[n][f])
        board_poses.append(invert(chained[best]) @ poses[best][f])
    index = {n: i for i, n in enumerate(names)}
    start = [Camera(n, intrinsics[n].size, intrinsics[n].K, intrinsics[n].distortion,
                    chained[n][:3, :3], chained[n][:3, 3]) for n in names]
    frame_index = {f: i for i, f in enumerate(frames)}
    observations = [(index[n], frame_index[f], detections[n][f])
                    for n in names for f in poses[n] if f in frame_index]
    free = None if refine_intrinsics is None else FREE_DISTORTION[refine_intrinsics]
    x0 = _Problem(start, index[reference], frames, observations, board, free).pack(
        [chained[n] for n in names], board_poses)
    problem, solution, observations, rejected = _adjust(
        start, index[reference], frames, observations, board, free, x0,
        dict(loss=loss, f_scale=loss_scale, max_nfev=max_evaluations), outlier_factor)
    cameras = problem.cameras_of(solution.x)
    board_poses = problem.board_poses_of(solution.x)
    residuals = solution.fun.reshape(-1, 2)
    rms = {n: float(np.sqrt(np.mean(np.sum(residuals[problem.cam == index[n]] ** 2, axis=1))))
           for n in names}
    n_views = {n: sum(o[0] == index[n] for o in observations) for n in names}
    if floor_frame is not None:
        f = frame_index[floor_frame]
        seen = np.array([cameras[index[n]].centre for n in names if floor_frame in poses[n]])
        world_to_current = floor_frame_transform(board_poses[f], seen, board_height)
    else:
        world_to_current = np.eye(4)
    cameras = [Camera(c.name, c.size, c.K, c.distortion,
                      *_split(transform(c.R, c.t) @ world_to_current)) for c in cameras]
    current_to_world = invert(world_to_current)
    return ExtrinsicCalibration(cameras, rms, n_views,
                                {f: current_to_world @ board_poses[frame_index[f]]
                                 for f in frames}, shared, rejected)


def _board_poses(detections, intrinsics, board: Board, max_view_error: float):
    """Per camera, the board's pose (4×4) in each frame where the camera sees enough of it,
    by PnP, and that view's RMS (px); views over ``max_view_error`` left out."""
    poses: dict[str, dict[int, np.ndarray]] = {}
    errors: dict[str, dict[int, float]] = {}
    for name in intrinsics:
        poses[name], errors[name] = {}, {}
        for frame, detection in detections[name].items():
            if len(detection) < max(board.min_corners, 4):
                continue
            T, rms = board_pose(detection, board, intrinsics[name])
            if rms <= max_view_error:
                poses[name][frame], errors[name][frame] = T, rms
    return poses, errors


def _adjust(start: list[Camera], reference: int, frames: list[int], observations: list,
            board: Board, free, x0: np.ndarray, options: dict, outlier_factor: float):
    """The bundle adjustment from ``x0``, again without the views whose RMS exceeds
    ``outlier_factor`` × the median view's (and 1 px) until none does: the problem, its
    solution, the observations kept and the views rejected (camera, frame, RMS)."""
    names = [camera.name for camera in start]
    rejected: list[tuple[str, int, float]] = []
    while True:
        problem = _Problem(start, reference, frames, observations, board, free)
        solution = least_squares(problem.residuals, x0, jac_sparsity=problem.sparsity(),
                                 x_scale="jac", loss=options["loss"],
                                 f_scale=options["f_scale"], method="trf",
                                 max_nfev=options["max_nfev"], ftol=1e-6)
        x0 = solution.x
        squared = np.sum(solution.fun.reshape(-1, 2) ** 2, axis=1)
        view = problem.cam * len(frames) + problem.frame
        views = np.unique(view)
        view_rms = np.array([np.sqrt(squared[view == v].mean()) for v in views])
        limit = max(outlier_factor * float(np.median(view_rms)), 1.0)
        bad = {int(v) for v, e in zip(views, view_rms, strict=True) if e > limit}
        if not bad:
            return problem, solution, observations, rejected
        rejected += [(names[v // len(frames)], frames[v % len(frames)], float(e))
                     for v, e in zip(views, view_rms, strict=True) if int(v) in bad]
        observations = [o for o in observations if o[0] * len(frames) + o[1] not in bad]


def _split(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return T[:3, :3], T[:3, 3]
