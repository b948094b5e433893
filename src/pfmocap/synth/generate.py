"""``pfmocap synth``: real motion capture rendered on a body through a camera rig, into a
session folder with exact ground truth.

1. The clip's frames ``frames`` (a slice of its own frames, counted from 0) are
   retargeted onto the standard skeleton and resampled to ``fps``; a frame 0 that
   is a rest pose added before the capture (CMU's cgspeed files) is left out.
2. The subject is the data-driven body with all 28 shape components drawn from
   the prior (``shape_seed``) and the first one set to give ``height``, wearing
   loose clothes: a smooth random offset of the surface along its normals
   (−1 … +2 cm on the shirt and trousers). No inverse crime: the tracker fits
   fewer components and no clothing.
3. The root's translation is scaled by the ratio of the body's pelvis height
   to the clip subject's, and the motion is lifted so that the body's lowest
   point touches the floor (z = 0) in the median frame.
4. A rig from :data:`pfmocap.geometry.rigs.RIG_LAYOUTS` is placed round the
   motion and zoomed so that the whole body, over the whole motion, fills 92 % of
   the pictures in the tightest camera of each image size (at most a 34° field of
   view across the longer side; a rig may mix sizes and portrait cameras).
5. Every camera renders the body over a textured room with its shadow; the
   noise preset (:mod:`pfmocap.synth.noise`) then spoils pictures, masks and the
   written calibration. truth.npz keeps the exact cameras (camera_names, camera_K,
   camera_R, camera_t, camera_distortion, camera_size: one (width, height) a camera)
   besides the body's truth.

Everything random is seeded: the same arguments write the same bytes.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.optimize import brentq

from pfmocap.body.pca import PcaBodyModel
from pfmocap.body.resample import resample_states
from pfmocap.body.retarget import retarget_clip
from pfmocap.errors import InputError
from pfmocap.files import check_replaceable, write_npz
from pfmocap.geometry.camera import CameraRig
from pfmocap.geometry.rigs import RIG_LAYOUTS, layout_sizes, named_rig
from pfmocap.io.bvh import read_bvh
from pfmocap.io.calibration import write_calibration_toml
from pfmocap.io.session import SESSION_MARKS, write_session_toml
from pfmocap.synth.noise import NoisePreset, noisy_image, noisy_mask, perturbed_camera, preset
from pfmocap.synth.render import (
    JOINT_CLOTHES,
    PART_COLOURS,
    render,
    room_background,
    vertex_normals,
)

CLOTHING_RANGE_M = (-0.01, 0.02)
IMAGE_MARGIN = 0.92  # the body stays within this fraction of each half-image
MIN_FOCAL_FRACTION = 0.3  # of the image's longer side: wider than this, the motion is too large
MAX_FOCAL_FRACTION = 1.6  # no narrower than this (a 34° field of view across the longer side)


@dataclass
class Subject:
    """The rendered body: shape β, clothing offsets (V, 3), face labels and colours."""

    model: PcaBodyModel
    beta: np.ndarray
    clothing: np.ndarray
    face_labels: np.ndarray
    colours: np.ndarray


def parse_frames(text: str | None) -> slice:
    """"A:B" → clip frames A … B−1 (from 0); "A:" to the end; None: all."""
    if text is None or text == "":
        return slice(None)
    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        start, stop = (int(p) if p.strip() else None for p in parts)
    except ValueError:
        raise InputError(f"--frames must be A:B (clip frames A to B-1, from 0), "
                         f"got {text!r}") from None
    if (start is not None and start < 0) or (stop is not None and start is not None
                                             and stop <= start):
        raise InputError(f"--frames {text!r} selects no frame")
    return slice(start, stop)


def subject_shape(model: PcaBodyModel, shape_seed: int, height: float | None) -> np.ndarray:
    """β drawn from the prior (clipped to ±2.5 sd), the first component set for ``height``."""
    rng = np.random.default_rng([shape_seed, 7])
    beta = np.clip(rng.standard_normal(model.n_shape), -2.5, 2.5)
    if height is None:
        return beta

    def excess(first: float) -> float:
        trial = beta.copy()
        trial[0] = first
        return model.measurements(trial)["height"] - height

    low, high = excess(-4.0), excess(4.0)
    if low * high > 0:
        limits = sorted([low + height, high + height])
        raise InputError(f"--height {height} m is outside what this shape reaches "
                         f"({limits[0]:.2f}–{limits[1]:.2f} m)")
    beta[0] = brentq(excess, -4.0, 4.0, xtol=1e-6)
    return beta


def clothing_offsets(model: PcaBodyModel, beta: np.ndarray, rng: np.random.Generator,
                     n_bumps: int = 40, width_m: float = 0.1) -> np.ndarray:
    """Loose clothes: a smooth random field on the shirt and trousers along the normals."""
    rest = model.rest_vertices(beta)
    normals = vertex_normals(rest, model.faces)
    names = model.skeleton.joint_names
    clothed = np.array([JOINT_CLOTHES[names[j].split("_")[-1]] in ("shirt", "trousers")
                        for j in model.owners])
    centres = rest[rng.choice(np.flatnonzero(clothed), n_bumps, replace=False)]
    amplitudes = rng.uniform(-1.0, 1.0, n_bumps)
    distance2 = ((rest[:, None, :] - centres[None]) ** 2).sum(-1)
    field = np.exp(-distance2 / (2 * width_m**2)) @ amplitudes
    field /= np.abs(field).max()
    low, high = CLOTHING_RANGE_M
    offset = np.where(field > 0, field * high, -field * low)
    # fade out where the clothes end (skin and shoes keep their own surface)
    weight = clothed.astype(float)
    for _ in range(3):
        weight = np.minimum(weight, _neighbour_mean(weight, model.faces))
    return (offset * weight)[:, None] * normals


def _neighbour_mean(values: np.ndarray, faces: np.ndarray) -> np.ndarray:
    total = np.zeros_like(values)
    count = np.zeros_like(values)
    for a, b in ((0, 1), (1, 2), (2, 0), (1, 0), (2, 1), (0, 2)):
        np.add.at(total, faces[:, a], values[faces[:, b]])
        np.add.at(count, faces[:, a], 1.0)
    return total / np.maximum(count, 1.0)


def make_subject(shape_seed: int, height: float | None, seed: int,
                 beta: np.ndarray | None = None) -> Subject:
    """The rendered subject: the shape of ``shape_seed`` and ``height`` (or ``beta``), its
    clothes from ``seed``."""
    model = PcaBodyModel()
    beta = subject_shape(model, shape_seed, height) if beta is None else np.asarray(beta)
    clothing = clothing_offsets(model, beta, np.random.default_rng([seed, 11]))
    names = model.skeleton.joint_names
    colours = np.array([PART_COLOURS[JOINT_CLOTHES[n.split("_")[-1]]] for n in names])
    a, b, c = model.owners[model.faces].T  # each face's label: its corners' majority owner
    face_labels = np.where((a == b) | (a == c), a, np.where(b == c, b, np.minimum(a, np.minimum(
        b, c))))
    return Subject(model, beta, clothing, face_labels, colours)


def motion_states(clip_path: str | os.PathLike, frames: slice, fps: float,
                  subject: Subject) -> tuple[np.ndarray, float]:
    """The clip's motion as states of the subject's skeleton at ``fps``, on the floor."""
    clip = read_bvh(clip_path)
    if clip.starts_with_added_rest_pose() and range(clip.n_frames)[frames][:1] == range(1):
        frames = slice(1, frames.stop, frames.step)  # not the capture: CMU's added T-pose
    n_selected = len(range(clip.n_frames)[frames])
    if n_selected == 0:
        raise InputError(f"{clip_path}: --frames selects none of its {clip.n_frames} frames")
    model, beta = subject.model, subject.beta
    skeleton = model.skeleton_for(beta)
    fitted = retarget_clip(clip, skeleton, frames=frames)
    states = fitted.states.copy()
    pelvis_height = model.rest_joints(beta)[0, 2]
    states[:, :3] *= pelvis_height / fitted.skeleton.offsets[0, 2]
    states = resample_states(skeleton, states, clip.fps, fps)
    lowest = np.array([model.vertices(beta, s[None], subject.clothing)[0, :, 2].min()
                       for s in states[::max(1, len(states) // 30)]])
    states[:, 2] -= np.median(lowest)
    return states, fitted.mean_residual_mm


def fit_rig(name: str, surface_points: np.ndarray, radius: float | None = None) -> CameraRig:
    """The named rig round the motion, zoomed out until every point stays in every picture;
    cameras of one image size share a focal length (their tightest)."""
    xy = surface_points[:, :2]
    centre = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    area = float(np.max(np.linalg.norm(xy - centre, axis=1)))
    layout = RIG_LAYOUTS[name]
    distance = radius if radius is not None else max(layout["radius"], area + 2.5)
    rig = named_rig(name, centre, distance)
    focal = {size: MAX_FOCAL_FRACTION * max(size) for size in layout_sizes(name)}
    for camera in rig:  # zoom in as far as the motion allows
        x = camera.to_camera(surface_points)
        if np.any(x[:, 2] <= 0.3):
            raise InputError(f"rig {name}: the motion passes behind or through camera "
                             f"{camera.name}; widen the rig with a larger radius")
        half_w, half_h = camera.size[0] / 2 * IMAGE_MARGIN, camera.size[1] / 2 * IMAGE_MARGIN
        focal[camera.size] = min(focal[camera.size], half_w / np.abs(x[:, 0] / x[:, 2]).max(),
                                 half_h / np.abs(x[:, 1] / x[:, 2]).max())
    if any(f < MIN_FOCAL_FRACTION * max(size) for size, f in focal.items()):
        raise InputError(f"the motion covers {2 * area:.1f} m: too much for rig {name} at "
                         f"{distance:.1f} m; cut it with --frames or widen the rig "
                         f"(--rig-radius)")
    return named_rig(name, centre, distance, [focal[camera.size] for camera in rig])


def rig_distance(cameras: CameraRig) -> float:
    """The cameras' horizontal distance from the middle of the rig, metres."""
    centres = np.array([c.centre[:2] for c in cameras])
    return round(float(np.linalg.norm(centres[0] - centres.mean(axis=0))), 3)


def focal_px(cameras: CameraRig) -> float | list[float]:
    """The cameras' focal length in pixels, rounded: one number, or one a camera where they
    differ (a rig of mixed sizes)."""
    focals = [round(float(c.K[0, 0]), 1) for c in cameras]
    return focals[0] if len(set(focals)) == 1 else focals


def truth_cameras(truth) -> CameraRig:
    """The exact cameras a synthetic session was rendered with, from its truth."""
    from pfmocap.geometry.camera import Camera

    names = truth["camera_names"]
    sizes = np.broadcast_to(truth["camera_size"], (len(names), 2))  # one a camera, or (2,)
    return CameraRig([Camera(str(n), tuple(int(v) for v in size), K, d, R, t)
                      for n, size, K, R, t, d in zip(
                          names, sizes, truth["camera_K"], truth["camera_R"], truth["camera_t"],
                          truth["camera_distortion"], strict=True)])


def truth_silhouettes(session, t: int) -> list[np.ndarray]:
    """The exact silhouettes (one bool (H, W) a camera) of frame ``t`` of a synthetic
    session, rendered again from its truth."""
    truth = session.truth
    if truth is None or "camera_K" not in truth:
        raise InputError(f"{session.path}: not a synthetic session with exact cameras")
    subject = make_subject(0, None, int(session.subject.get("seed", 0)), beta=truth["shape"])
    vertices = subject.model.vertices(subject.beta, truth["states"][t:t + 1],
                                      subject.clothing)[0]
    background = None
    masks = []
    for camera in truth_cameras(truth):
        if background is None or background.shape[:2] != camera.size[::-1]:
            background = np.zeros(camera.size[::-1] + (3,))
        masks.append(render(camera, vertices, subject.model.faces, subject.face_labels,
                            subject.colours, background, shadow=False).mask)
    return masks


def synthesise(clip_path: str | os.PathLike, out: str | os.PathLike, rig: str = "humaneva4",
               frames: slice = slice(None), fps: float = 60.0, noise: str = "realistic",
               height: float | None = None, shape_seed: int = 0, seed: int = 0,
               rig_radius: float | None = None, overwrite: bool = False,
               progress: bool = True) -> Path:
    """Write a synthetic session to ``out`` (see the module's docstring); returns its path."""
    out = Path(out)
    noise_preset = preset(noise)
    if rig not in RIG_LAYOUTS:
        raise InputError(f"unknown rig {rig!r}; choose one of {', '.join(RIG_LAYOUTS)}")
    if fps <= 0:
        raise InputError(f"--fps must be positive, got {fps}")
    check_replaceable(out, "session", SESSION_MARKS, overwrite)
    subject = make_subject(shape_seed, height, seed)
    states, residual_mm = motion_states(clip_path, frames, fps, subject)
    model, beta = subject.model, subject.beta
    sample = states[::max(1, len(states) // 20)]
    points = model.vertices(beta, sample, subject.clothing).reshape(-1, 3)
    cameras = fit_rig(rig, points, rig_radius)

    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        shutil.rmtree(partial)
    for folder in ("frames", "masks", "background"):
        for camera in cameras:
            if folder != "background":
                (partial / folder / camera.name).mkdir(parents=True, exist_ok=True)
    (partial / "background").mkdir(exist_ok=True)
    plates = _write_plates(partial / "background", cameras, noise_preset, seed)
    dropping = int(np.random.default_rng([seed, 103]).integers(len(cameras))) \
        if noise_preset.drop_rate > 0 else -1
    previous: dict[int, np.ndarray] = {}
    iterator = range(len(states))
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc=f"rendering {len(cameras)} cameras", unit="frame")
    for t in iterator:
        vertices = model.vertices(beta, states[t:t + 1], subject.clothing)[0]
        normals = vertex_normals(vertices, model.faces)
        for c, camera in enumerate(cameras):
            rng = np.random.default_rng([seed, t, c])
            frame_name = f"{t:06d}.png"
            if c == dropping and t > 0 and rng.uniform() < noise_preset.drop_rate:
                cv2.imwrite(str(partial / "frames" / camera.name / frame_name), previous[c])
                continue  # a dropped frame: the camera repeats itself, and there is no mask
            view = render(camera, vertices, model.faces, subject.face_labels, subject.colours,
                          plates[c], normals)
            picture = noisy_image(view.image, noise_preset, rng)
            previous[c] = picture
            cv2.imwrite(str(partial / "frames" / camera.name / frame_name), picture)
            cv2.imwrite(str(partial / "masks" / camera.name / frame_name),
                        noisy_mask(view.mask, noise_preset, rng, view.shadow))
    calibration_rng = np.random.default_rng([seed, 104])
    written = CameraRig([perturbed_camera(c, noise_preset, calibration_rng) for c in cameras])
    write_calibration_toml(written, partial / "calibration.toml",
                           metadata={"source": "pfmocap synth", "noise": noise})
    write_session_toml(partial / "session.toml", fps=fps, n_frames=len(states),
                       cameras=cameras.names, subject={
                           "source": "pfmocap synth", "clip": Path(clip_path).name,
                           "clip_frames": f"{frames.start or 0}:{frames.stop or ''}",
                           "rig": rig, "rig_radius_m": rig_distance(cameras),
                           "focal_px": focal_px(cameras), "noise": noise,
                           "seed": seed, "shape_seed": shape_seed,
                           "height_m": round(float(model.measurements(beta)["height"]), 4),
                           "retarget_residual_mm": round(float(residual_mm), 2),
                           "notes": "data-driven body, all shape components, loose clothing "
                                    "(-1…+2 cm); truth.npz has its joints"})
    _write_truth(partial / "truth.npz", model, beta, states, fps, cameras)
    if out.exists():
        shutil.rmtree(out)
    partial.rename(out)
    return out


def _write_plates(folder: Path, cameras: CameraRig, noise: NoisePreset,
                  seed: int) -> list[np.ndarray]:
    """Each camera's empty room (float RGB in [0, 1]), its noisy picture written to
    ``folder``/CAMERA.png as the session's background plate."""
    plates = []
    camera_xy = np.array([c.centre[:2] for c in cameras])
    room_centre = camera_xy.mean(axis=0)
    half_size = max(6.0, float(np.abs(camera_xy - room_centre).max()) + 1.5)  # cameras inside
    for c, camera in enumerate(cameras):
        plate = room_background(camera, np.random.default_rng([seed, 101, c]), room_centre,
                                half_size)
        plates.append(plate)
        picture = np.clip(plate * 255 + 0.5, 0, 255).astype(np.uint8)
        cv2.imwrite(str(folder / f"{camera.name}.png"),
                    noisy_image(picture, noise, np.random.default_rng([seed, 102, c])))
    return plates


def _write_truth(path: Path, model, beta: np.ndarray, states: np.ndarray, fps: float,
                 cameras: CameraRig) -> None:
    """truth.npz: the joints, states and shape rendered, and the exact cameras."""
    write_npz(path, joint_names=np.array(model.skeleton.joint_names),
              positions=model.joints(beta, states), states=states, shape=beta,
              model=np.array("pca"), fps=np.array(fps),
              camera_names=np.array(cameras.names), camera_K=np.array([c.K for c in cameras]),
              camera_R=np.array([c.R for c in cameras]),
              camera_t=np.array([c.t for c in cameras]),
              camera_distortion=np.array([c.distortion for c in cameras]),
              camera_size=np.array([c.size for c in cameras]))
