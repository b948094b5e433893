"""A whole rig calibrated from board images: each camera's intrinsics, then every camera's
pose from synchronised views, into a :class:`CameraRig` and a calibration.toml."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfmocap.calibrate.boards import Board, Detection
from pfmocap.calibrate.extrinsics import ExtrinsicCalibration, calibrate_extrinsics
from pfmocap.calibrate.intrinsics import ADVISED_VIEWS, IntrinsicCalibration, calibrate_intrinsics
from pfmocap.calibrate.sources import Source, detect_board
from pfmocap.errors import InputError
from pfmocap.geometry.camera import Camera, CameraRig


@dataclass
class CalibrationResult:
    """A calibrated rig: the cameras, each camera's intrinsic fit, the extrinsic adjustment
    (None for intrinsics only), and how many boards were found in each camera's images."""

    rig: CameraRig
    intrinsics: dict[str, IntrinsicCalibration | None]
    extrinsics: ExtrinsicCalibration | None
    intrinsic_detections: dict[str, int] = field(default_factory=dict)
    extrinsic_detections: dict[str, int] = field(default_factory=dict)

    @property
    def rms(self) -> dict[str, float]:
        """Each camera's final reprojection RMS in pixels (the adjustment's, else the
        intrinsic fit's)."""
        if self.extrinsics is not None:
            return dict(self.extrinsics.rms)
        return {n: c.rms for n, c in self.intrinsics.items() if c is not None}

    def summary(self) -> str:
        """A few lines per camera: boards found, focal length, principal point (± OpenCV's
        standard deviation), RMS; a caution where fewer views than advised were used."""
        lines = []
        few = []
        for camera in self.rig:
            fit = self.intrinsics.get(camera.name)
            found = self.intrinsic_detections.get(camera.name)
            text = f"{camera.name}: "
            if fit is not None:
                text += (f"intrinsics from {fit.n_used} of {found} boards found "
                         f"({len(fit.rejected)} rejected), RMS {fit.rms:.3f} px; ")
            text += f"f = {camera.K[0, 0]:.1f}, {camera.K[1, 1]:.1f} px, "
            if fit is not None and np.all(np.isfinite(fit.sigma)):
                text += (f"c = {camera.K[0, 2]:.1f} ± {fit.sigma[2]:.1f}, "
                         f"{camera.K[1, 2]:.1f} ± {fit.sigma[3]:.1f} px")
            else:
                text += f"c = {camera.K[0, 2]:.1f}, {camera.K[1, 2]:.1f} px"
            if fit is not None and fit.n_used < ADVISED_VIEWS:
                few.append(camera.name)
            if self.extrinsics is not None:
                text += (f"; pose from {self.extrinsics.n_views[camera.name]} views, "
                         f"RMS {self.extrinsics.rms[camera.name]:.3f} px; centre "
                         f"{np.array2string(camera.centre, precision=3)} m")
            lines.append(text)
        if few:
            lines.append(
                f"caution: {', '.join(few)} used fewer than {ADVISED_VIEWS} board views; the "
                f"principal point may be off by more than its ± says (add views with the "
                f"board tilted, near the image's corners)")
        return "\n".join(lines)

    def write(self, path: str | os.PathLike) -> Path:
        """Write the rig as calibration.toml (aniposelib / Pose2Sim layout, metres)."""
        from pfmocap.io.calibration import write_calibration_toml

        rms = self.rms
        return write_calibration_toml(self.rig, path, metadata={
            "adjusted": self.extrinsics is not None,
            "error": float(np.sqrt(np.mean(np.square(list(rms.values()))))) if rms else 0.0,
            "source": "pfmocap calibrate"})


def _detect(sources: Mapping[str, Source], board: Board, every: int, progress: bool,
            cache: dict) -> dict[str, tuple[dict[int, Detection], tuple[int, int], int]]:
    out = {}
    for name, source in sources.items():
        key = (str(Path(source).resolve()), every)
        if key not in cache:
            cache[key] = detect_board(source, board, every, progress, label=name)
        out[name] = cache[key]
    return out


def calibrate_rig(intrinsic_sources: Mapping[str, Source | Camera],
                  extrinsic_sources: Mapping[str, Source] | None, board: Board,
                  extrinsic_board: Board | None = None, floor_frame: int | None = None,
                  origin_camera: str | None = None, board_height: float = 0.0,
                  distortion: str = "standard", refine_intrinsics: bool = False,
                  every: int = 1, extrinsic_every: int | None = None,
                  max_view_error: float | None = None, progress: bool = True,
                  extrinsics: bool = True) -> CalibrationResult:
    """Calibrate a rig from board images.

    ``intrinsic_sources``: camera name → image folder, video or image of the board (or a
    :class:`Camera` whose intrinsics to keep). ``extrinsic_sources``: camera name →
    synchronised folder or video, frames matched by position (default: the intrinsic
    sources, where those are synchronised); with ``extrinsics=False`` no poses are
    computed. The world sits on the floor under the board of ``floor_frame`` (z up), else
    in ``origin_camera`` (default: the first camera). ``every``: read every n-th frame."""
    if not intrinsic_sources:
        raise InputError("no cameras to calibrate")
    cache: dict = {}
    fits: dict[str, IntrinsicCalibration | None] = {}
    cameras: dict[str, Camera] = {}
    found: dict[str, int] = {}
    to_detect = {n: s for n, s in intrinsic_sources.items() if not isinstance(s, Camera)}
    detected = _detect(to_detect, board, every, progress, cache)
    for name, source in intrinsic_sources.items():
        if isinstance(source, Camera):
            fits[name] = None
            cameras[name] = Camera(name, source.size, source.K, source.distortion)
            continue
        detections, size, n_images = detected[name]
        found[name] = len(detections)
        fit = calibrate_intrinsics(detections, board, size, name, distortion, max_view_error,
                                   n_images=n_images)
        fits[name] = fit
        cameras[name] = Camera(name, size, fit.K, fit.distortion)
    if not extrinsics or len(cameras) == 1:
        return CalibrationResult(CameraRig(list(cameras.values())), fits, None, found)
    if extrinsic_sources is None:
        bad = [n for n, s in intrinsic_sources.items() if isinstance(s, Camera)]
        if bad:
            raise InputError(f"cameras {bad} have no images for their poses: give extrinsic "
                             "sources")
        extrinsic_sources = intrinsic_sources  # type: ignore[assignment]
    unknown = sorted(set(extrinsic_sources) ^ set(cameras))
    if unknown:
        raise InputError(f"the intrinsic and extrinsic sources name different cameras: "
                         f"{unknown}")
    extrinsic_board = extrinsic_board or board
    if extrinsic_board is not board:
        cache = {}
    detected = _detect(extrinsic_sources, extrinsic_board,
                       every if extrinsic_every is None else extrinsic_every, progress, cache)
    views = {n: detected[n][0] for n in cameras}
    for name, (_, size, _) in detected.items():
        if tuple(size) != tuple(cameras[name].size):
            raise InputError(f"camera {name!r}: extrinsic images are {size[0]}×{size[1]}, its "
                             f"intrinsics are for {cameras[name].size[0]}×"
                             f"{cameras[name].size[1]}")
    result = calibrate_extrinsics(views, cameras, extrinsic_board, floor_frame, origin_camera,
                                  board_height, distortion if refine_intrinsics else None)
    return CalibrationResult(CameraRig(result.cameras), fits, result, found,
                             {n: len(v) for n, v in views.items()})
