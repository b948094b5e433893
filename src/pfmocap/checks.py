"""Checks of a result against the session's own pictures, with no ground truth.

* Mask agreement: the tracked body (the result's shape and states, the whole mesh) drawn
  into every camera by the project's rasteriser (:func:`pfmocap.vision.raster.rasterise`)
  and compared with the session's foreground mask: intersection over union per camera
  and frame, summarised per camera (mean, median, min, frames under :data:`IOU_LOW`).
  A frame whose mask is empty or missing has no IoU (NaN) and is named in the notes.
* Cross-view (leave one camera out): a result tracked without a camera
  (``pfmocap track --leave-out CAM``, recorded as ``left_out_camera`` in its settings)
  is checked in that camera, which the tracker never saw; :func:`cross_view_track`
  tracks a result's frames again without a given camera, with the result's own
  settings and subject.
* Keypoint reprojection: the tracked joints projected into each camera against the 2D
  keypoints of ``SESSION/keypoints.npz`` (:func:`keypoint_reprojection`; None when the
  session has none).
* Keypoint triangulation: the tracked joints against the joints triangulated from the
  keypoints of three or more cameras that agree (:func:`keypoint_triangulation`): a 3D
  comparison with an independent estimate, in millimetres.
"""

from __future__ import annotations

import dataclasses
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from pfmocap.body import skeletons
from pfmocap.errors import InputError
from pfmocap.vision.raster import intersection_over_union, rasterise

#: an IoU under this in a frame is counted as a poor fit of that camera's mask
IOU_LOW = 0.5
#: the 2D keypoints of a session, when it has them
KEYPOINTS_FILE = "keypoints.npz"
#: a camera whose IoU falls this far under the better-fitting half of the cameras' (their
#: median) in a frame disagrees with them there; flagged when it does in DISAGREEING_SHARE
#: of its frames, DISAGREEING_FRAMES at least (:func:`disagreeing_cameras`)
DISAGREEMENT_IOU = 0.1
DISAGREEING_SHARE, DISAGREEING_FRAMES = 0.5, 10


@dataclass
class MaskAgreement:
    """IoU (T, C) of the tracked silhouette with the session's masks, NaN where a mask is
    missing or empty, for session frames ``frames`` and cameras ``cameras``."""

    frames: np.ndarray
    cameras: list[str]
    iou: np.ndarray
    empty: dict[str, list[int]] = field(default_factory=dict)
    missing: dict[str, list[int]] = field(default_factory=dict)

    def column(self, camera: str) -> np.ndarray:
        """The IoU per frame of one camera (NaN where it has no mask to compare with)."""
        if camera not in self.cameras:
            raise InputError(f"no IoU for camera {camera!r}; checked {self.cameras}")
        return self.iou[:, self.cameras.index(camera)]

    def camera_summary(self, camera: str) -> dict:
        """Mean, median and min IoU of one camera over its frames with a mask, how many
        frames that is, and how many of them are under :data:`IOU_LOW`."""
        return _summary(self.column(camera))

    def overall(self, cameras: list[str] | None = None) -> dict:
        """:meth:`camera_summary` over every frame of ``cameras`` (default all) together."""
        chosen = self.cameras if cameras is None else cameras
        return _summary(np.concatenate([self.column(c) for c in chosen]))

    def notes(self) -> list[str]:
        """Where no IoU could be measured, camera by camera, in words."""
        out = []
        for camera in self.cameras:
            for what, frames in (("empty", self.empty.get(camera, [])),
                                 ("missing", self.missing.get(camera, []))):
                if frames:
                    shown = ", ".join(str(t) for t in frames[:8]) + (" …" if len(frames) > 8
                                                                     else "")
                    out.append(f"{camera}: mask {what} in {len(frames)} of {len(self.frames)} "
                               f"frames ({shown}): no IoU there")
        return out


def _summary(values: np.ndarray) -> dict:
    measured = values[np.isfinite(values)]
    if measured.size == 0:
        return {"frames": 0, "mean": None, "median": None, "min": None, "frames_below": 0}
    return {"frames": int(measured.size), "mean": float(measured.mean()),
            "median": float(np.median(measured)), "min": float(measured.min()),
            "frames_below": int((measured < IOU_LOW).sum())}


def mask_agreement(session, model, shape: np.ndarray, states: np.ndarray, frames,
                   cameras: list[str] | None = None) -> MaskAgreement:
    """IoU of body ``model`` with ``shape`` at ``states`` (T, D) — session frames
    ``frames`` (T,) — against the session's masks in ``cameras`` (names; default all)."""
    if not session.has_masks:
        raise InputError(f"{session.path}: the session has no masks/ to check the result "
                         f"against (make them with `pfmocap masks {session.path}`)")
    frames = np.asarray(frames, dtype=int)
    states = np.atleast_2d(np.asarray(states, dtype=float))
    if len(states) != len(frames):
        raise InputError(f"{len(states)} states for {len(frames)} frames")
    names = list(session.cameras.names if cameras is None else cameras)
    rig = [session.cameras[name] for name in names]  # an unknown name raises, naming it
    iou = np.full((len(frames), len(names)), np.nan)
    empty: dict[str, list[int]] = {name: [] for name in names}
    missing: dict[str, list[int]] = {name: [] for name in names}
    with ThreadPoolExecutor(max_workers=max(1, len(rig))) as pool:  # PNGs decode without the GIL
        for k, t in enumerate(frames):
            vertices = model.vertices(shape, states[k:k + 1])[0]
            masks = list(pool.map(lambda camera, t=int(t): session.mask(t, camera.name), rig))
            for c, (camera, mask) in enumerate(zip(rig, masks, strict=True)):
                if mask is None:
                    missing[camera.name].append(int(t))
                    continue
                width, height = camera.size
                if mask.shape != (height, width):
                    raise InputError(f"{session.path}: the mask of camera {camera.name!r} at frame "
                                     f"{t} is {mask.shape[1]}×{mask.shape[0]} px, the camera "
                                     f"{width}×{height}")
                if not mask.any():
                    empty[camera.name].append(int(t))
                    continue
                silhouette = rasterise(camera.project(vertices), model.faces, camera.size)
                iou[k, c] = intersection_over_union(silhouette, mask)
    return MaskAgreement(frames, names, iou, empty, missing)


def result_agreement(saved, session, cameras: list[str] | None = None) -> MaskAgreement:
    """:func:`mask_agreement` of a saved result (:func:`pfmocap.io.results.read_result`)."""
    from pfmocap.body import load_body_model

    model = load_body_model(str(saved.arrays["model"]))
    frames = saved.arrays["frames"]
    if len(frames) and int(frames.max()) >= session.n_frames:
        raise InputError(f"{saved.path} has frames up to {int(frames.max())}, beyond the "
                         f"{session.n_frames} of {session.path}")
    return mask_agreement(session, model, saved.arrays["shape"], saved.arrays["states"],
                          frames, cameras)


def disagreeing_cameras(iou: np.ndarray, cameras: list[str]) -> dict[str, dict]:
    """The cameras whose silhouettes disagree with the others' for many frames — moved
    since the calibration, or their masks of something else — from IoU (T, C) of one
    tracked body with each camera's masks (NaN: none). In each frame with three or more
    IoUs the better-fitting half of the cameras sets the mark (their median): a camera
    DISAGREEMENT_IOU or more under it disagrees there. Per camera that does so in
    DISAGREEING_SHARE of its frames and DISAGREEING_FRAMES or more: how many frames, out of
    how many, its median IoU and the mark's. (A camera 10 cm off on a four-corner rig pulls
    the tracked body sideways, and the camera opposite it, which sees the same sideways
    direction, disagrees as well: silhouettes cannot tell which of the two moved.)"""
    iou = np.asarray(iou, dtype=float)
    flagged: dict[str, dict] = {}
    if iou.ndim != 2 or iou.shape[1] != len(cameras):
        return flagged
    measured = np.isfinite(iou)
    usable = measured.sum(axis=1) >= 3  # two cameras cannot outvote each other
    ranked = -np.sort(-np.where(measured, iou, -np.inf), axis=1)  # best first, -inf last
    mark = np.full(len(iou), np.nan)
    for t in np.flatnonzero(usable):
        better = ranked[t, :int(np.ceil(measured[t].sum() / 2))]
        mark[t] = np.median(better)
    for c, name in enumerate(cameras):
        frames = usable & measured[:, c]
        if not frames.any():
            continue
        under = int((mark[frames] - iou[frames, c] >= DISAGREEMENT_IOU).sum())
        if under >= max(DISAGREEING_FRAMES, DISAGREEING_SHARE * frames.sum()):
            flagged[name] = {"frames": under, "of": int(frames.sum()),
                             "median_iou": float(np.median(iou[frames, c])),
                             "others_median_iou": float(np.median(mark[frames]))}
    return flagged


def camera_notes(frames: np.ndarray, cameras: list[str], seen: np.ndarray | None,
                 iou: np.ndarray | None) -> list[str]:
    """What a track should say of its cameras, in words: the frames each camera had no
    picture of (tracked with the others there), and the cameras that disagree with the
    others (:func:`disagreeing_cameras`)."""
    from pfmocap.io.session import frame_ranges

    notes = []
    if seen is not None:
        for c, name in enumerate(cameras):
            dropped = np.asarray(frames)[~np.asarray(seen)[:, c]]
            if len(dropped):
                notes.append(f"{name} has no picture of {len(dropped)} frame"
                             f"{'s' if len(dropped) > 1 else ''} ({frame_ranges(dropped)}): "
                             f"tracked there with the other {len(cameras) - 1} cameras")
    flagged = {} if iou is None else disagreeing_cameras(iou, cameras)
    for name, found in flagged.items():
        notes.append(f"{name} disagrees with the other cameras in {found['frames']} of "
                     f"{found['of']} frames (silhouette IoU {found['median_iou']:.2f} against "
                     f"{found['others_median_iou']:.2f}): moved since the calibration, or "
                     "its masks are of something else?")
    if len(flagged) > 1:
        notes.append(f"{' and '.join(flagged)} may be one camera off and one that sees the "
                     "same direction: silhouettes cannot tell which of them moved")
    if flagged:
        notes.append("check the camera (knocked, or its mount turned?) and calibrate again, "
                     "or track without it (--leave-out CAM)")
    return notes


def left_out_camera(saved) -> str | None:
    """The camera a result was tracked without (``pfmocap track --leave-out``), or None."""
    camera = saved.settings.get("left_out_camera")
    return None if camera is None else str(camera)


def session_without(session, camera: str):
    """The session with ``camera`` left out: the tracker sees only the others."""
    if camera not in session.cameras.names:
        raise InputError(f"{session.path}: no camera named {camera!r} to leave out; the "
                         f"session has {session.cameras.names}")
    if len(session.cameras) < 2:
        raise InputError(f"{session.path}: one camera only, none left to track with "
                         f"without {camera!r}")
    from pfmocap.geometry.camera import CameraRig

    kept = [c for c in session.cameras if c.name != camera]
    others = dataclasses.replace(
        session, cameras=CameraRig(kept),
        frames_by_camera={k: v for k, v in session.frames_by_camera.items() if k != camera},
        masks_by_camera={k: v for k, v in session.masks_by_camera.items() if k != camera},
        backgrounds={k: v for k, v in session.backgrounds.items() if k != camera})
    if hasattr(others, "forget_keypoints"):  # read again for the cameras kept
        others.forget_keypoints()
    return others


def cross_view_track(saved, session, camera: str, progress: bool = False) -> np.ndarray:
    """The states (T, D) of the result's frames tracked again without ``camera``: the
    result's tracker settings, likelihood level and subject (shape and start pose, as
    found with every camera), smoothed if the result was. Costs one track."""
    from pfmocap.body import load_body_model
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood

    settings = saved.settings
    subject = settings.get("subject")
    if not subject or "tracker" not in settings:
        raise InputError(f"{saved.path}/settings.json records no subject or tracker settings "
                         f"to track again with")
    frames = [int(t) for t in saved.arrays["frames"]]
    start = subject.get("frame_states", {}).get(str(frames[0]))
    start = np.asarray(subject["initial_state"] if start is None else start, dtype=float)
    known = {f.name for f in dataclasses.fields(TrackerSettings)}
    tracker_settings = TrackerSettings(**{k: v for k, v in settings["tracker"].items()
                                          if k in known})
    model = load_body_model(str(saved.arrays["model"]))
    shape = saved.arrays["shape"]
    others = session_without(session, camera)
    recorded = settings.get("likelihood", {})
    options = {} if recorded.get("level") is None else {"level": int(recorded["level"])}
    if "keypoints" in recorded:  # whether the result's likelihood used the 2D keypoints
        options["keypoints"] = bool(recorded["keypoints"])
    likelihood = tracking_likelihood(model, shape, others.cameras, **options)
    tracker = Tracker(model, shape, likelihood, tracker_settings)
    result = tracker.track(others, start, range(frames[0], frames[-1] + 1), progress=progress)
    if "filtered_states" in saved.arrays:
        from pfmocap.tracking.smoothing import smooth_result

        result = smooth_result(result, tracker.skeleton, session.fps)
    by_frame = dict(zip(result.frames.tolist(), result.states, strict=True))
    return np.array([by_frame[t] for t in frames])


def cross_view(saved, session, progress: bool = True) -> dict[str, dict]:
    """For each camera of the session, the IoU summary in it of the result's frames
    tracked again without it (:func:`cross_view_track`): as many tracks as cameras."""
    from pfmocap.body import load_body_model

    model = load_body_model(str(saved.arrays["model"]))
    frames = saved.arrays["frames"]
    summaries = {}
    for k, camera in enumerate(session.cameras.names):
        if progress:
            print(f"cross-view {k + 1} of {len(session.cameras)}: tracking {len(frames)} "
                  f"frames without {camera}", file=sys.stderr, flush=True)
        states = cross_view_track(saved, session, camera, progress=progress)
        seen = mask_agreement(session, model, saved.arrays["shape"], states, frames, [camera])
        summaries[camera] = seen.camera_summary(camera)
    return summaries


def _distance_summary(values: list[float], unit: str) -> dict:
    """How many were compared, their median and 90th percentile (``median_UNIT``,
    ``p90_UNIT``; None where none was)."""
    if not values:
        return {"compared": 0, f"median_{unit}": None, f"p90_{unit}": None}
    return {"compared": len(values), f"median_{unit}": float(np.median(values)),
            f"p90_{unit}": float(np.percentile(values, 90))}


def _distance_table(heading: list[str], rows: list, unit: str, width: int,
                    nothing: str) -> list[str]:
    """Lines of a table of :func:`_distance_summary` rows (name, summary)."""
    lines = list(heading)
    for name, row in rows:
        if not row["compared"]:
            lines.append(f"  {name:12s}  {nothing}")
        else:
            lines.append(f"  {name:12s} {row[f'median_{unit}']:7.1f} {row[f'p90_{unit}']:7.1f} "
                         f"{row['compared']:{width}d}")
    return lines


def keypoint_reprojection(saved, session) -> dict | None:
    """The tracked joints projected into every camera against the session's 2D keypoints
    (``SESSION/keypoints.npz``; those of visibility ≥ 0.5, of the joints they stand for):
    per camera and per joint, the median and 90th-percentile distance in pixels and how
    many were compared; None when the session has no keypoints. The detector errs too
    (25–60 mm at the joint on rendered frames), so this is agreement, not accuracy."""
    from pfmocap.vision.keypoints import JOINT_LANDMARKS

    keypoints = session.keypoints
    if keypoints is None:
        return None
    names = list(saved.joint_names)
    used = [(joint, names.index(joint), landmark) for joint, landmark in JOINT_LANDMARKS.items()
            if joint in names]
    per_camera: dict[str, list[float]] = {c: [] for c in session.cameras.names}
    per_joint: dict[str, list[float]] = {joint: [] for joint, _, _ in used}
    for k, t in enumerate(saved.arrays["frames"]):
        seen = keypoints.at(int(t))
        if seen is None:
            continue
        joints = saved.joints[k]
        for c, camera in enumerate(session.cameras):
            pixels = camera.project(joints)
            for joint, j, landmark in used:
                x, y, visibility = seen[c, landmark]
                if visibility >= 0.5 and np.all(np.isfinite(pixels[j])):
                    error = float(np.hypot(pixels[j, 0] - x, pixels[j, 1] - y))
                    per_camera[camera.name].append(error)
                    per_joint[joint].append(error)

    def summary(errors: list[float]) -> dict:
        return _distance_summary(errors, "px")

    every = [e for errors in per_camera.values() for e in errors]
    return {"file": str(session.path / KEYPOINTS_FILE), "overall": summary(every),
            "per_camera": {c: summary(e) for c, e in per_camera.items()},
            "per_joint": {j: summary(e) for j, e in per_joint.items()}}


#: the limbs' joints of the triangulation check's headline figure
LIMB_JOINTS = skeletons.LIMB_JOINTS


def keypoint_triangulation(saved, session, min_views: int = 3) -> dict | None:
    """The tracked joints against those triangulated from the session's 2D keypoints
    (:func:`pfmocap.vision.keypoints.triangulate_joints`, ``min_views`` cameras or more):
    per joint the median and 90th-percentile distance in mm and how many frames were
    compared, and the median over the limbs' joints (:data:`LIMB_JOINTS`); None when
    the session has no keypoints. The detector's landmarks are not the skeleton's joint
    centres (the ankles' sit ~5 cm up the shin), so this bounds the error more than it
    measures it; ``landmarks`` has the same figures for the tracked body's landmarks —
    its joints moved by the detector's offsets learnt on renders
    (:func:`pfmocap.vision.keypoints.landmark_positions`), the heels and toe tips too."""
    from pfmocap.vision.keypoints import landmark_sites, triangulate_joints

    keypoints = session.keypoints
    if keypoints is None:
        return None
    names = list(saved.joint_names)
    landmark_names, landmarks = _tracked_landmarks(saved)
    which = {site: landmark for site, (_, landmark) in landmark_sites().items()}
    per_joint: dict[str, list[float]] = {}
    per_landmark: dict[str, list[float]] = {}
    for k, t in enumerate(saved.arrays["frames"]):
        for joint, point in triangulate_joints(keypoints, session.cameras, int(t),
                                               min_views, which=which).items():
            if joint in names:
                distance = 1000 * float(np.linalg.norm(saved.joints[k, names.index(joint)]
                                                       - point))
                per_joint.setdefault(joint, []).append(distance)
            if joint in landmark_names:
                distance = 1000 * float(np.linalg.norm(
                    landmarks[k, landmark_names.index(joint)] - point))
                per_landmark.setdefault(joint, []).append(distance)

    def summaries(found: dict[str, list[float]], order: list[str]) -> dict:
        limbs = [d for joint in LIMB_JOINTS for d in found.get(joint, [])]
        return {"limbs": _distance_summary(limbs, "mm"),
                "overall": _distance_summary([d for ds in found.values() for d in ds], "mm"),
                "per_joint": {joint: _distance_summary(found[joint], "mm")
                              for joint in order if joint in found}}

    return {"min_views": min_views, **summaries(per_joint, names),
            "landmarks": summaries(per_landmark, landmark_names)}


def _tracked_landmarks(saved) -> tuple[list[str], np.ndarray]:
    """The keypoints' landmarks (the joints', the feet's) a result's skeleton has, and where
    the detector would put them on the tracked body, (T, K, 3)."""
    from pfmocap.body import load_body_model
    from pfmocap.vision.keypoints import landmark_positions, landmark_sites

    skeleton = load_body_model(str(saved.arrays["model"])).skeleton_for(saved.arrays["shape"])
    names = [site for site, (joint, _) in landmark_sites().items()
             if joint in skeleton.joint_names]
    transforms, joints = skeleton.forward_kinematics(saved.arrays["states"])
    return names, landmark_positions(skeleton, transforms, joints, names)


def triangulation_table(figures: dict) -> list[str]:
    """Lines of :func:`keypoint_triangulation`'s figures for ``pfmocap eval``."""
    lines = []
    for what, found in (("the tracked joints", figures),
                        ("the tracked body's landmarks, its joints moved by the detector's "
                         "offsets learnt on renders,", figures["landmarks"])):
        heading = [f"joints triangulated from the keypoints of {figures['min_views']}+ "
                   f"cameras (mm; {what} against them):",
                   "  joint         median     p90  frames"]
        rows = [*found["per_joint"].items(), ("limbs", found["limbs"]),
                ("all", found["overall"])]
        lines += _distance_table(heading, rows, "mm", 7, "never triangulated")
    return lines


def keypoint_table(figures: dict) -> list[str]:
    """Lines of :func:`keypoint_reprojection`'s figures for ``pfmocap eval``."""
    heading = ["keypoint reprojection (px; tracked joints against the detector's keypoints):",
               "  camera        median     p90  compared"]
    rows = [*figures["per_camera"].items(), ("all", figures["overall"])]
    return _distance_table(heading, rows, "px", 9, "no keypoint seen")


def iou_figures(agreement: MaskAgreement, left_out: str | None = None,
                cross_view: dict[str, dict] | None = None) -> dict:
    """The mask IoU figures of ``pfmocap eval``: each camera's summary, the overall one of
    the cameras tracked with, the cross-view summaries (the left-out camera's, or those
    of :func:`cross_view_track` runs) and the notes."""
    tracked = [c for c in agreement.cameras if c != left_out]
    if left_out is not None:
        cross_view = {left_out: agreement.camera_summary(left_out), **(cross_view or {})}
    return {"threshold": IOU_LOW, "frames": int(len(agreement.frames)),
            "per_camera": {c: agreement.camera_summary(c) for c in agreement.cameras},
            "overall": agreement.overall(tracked), "left_out_camera": left_out,
            "cross_view": cross_view or None, "notes": agreement.notes()}


def _row(label: str, summary: dict, width: int) -> str:
    if summary["frames"] == 0:
        return f"  {label:{width}s}      no frame with a mask to compare with"
    return (f"  {label:{width}s} {summary['mean']:6.3f} {summary['median']:7.3f} "
            f"{summary['min']:6.3f}  {summary['frames_below']:3d} of {summary['frames']}")


def iou_table(figures: dict) -> list[str]:
    """:func:`iou_figures` as lines of text: a row a camera, the overall row, the
    cross-view rows, the notes."""
    left_out = figures["left_out_camera"]
    cross_view = figures["cross_view"] or {}
    names = list(figures["per_camera"]) + ["all tracked" if left_out else "all"]
    width = max(len(n) for n in names + ["camera"])
    lines = [f"mask IoU, the tracked body's silhouette against each camera's mask "
             f"({figures['frames']} frames):",
             f"  {'camera':{width}s}   mean  median    min  frames < {figures['threshold']:g}"]
    lines += [_row(name, summary, width) for name, summary in figures["per_camera"].items()
              if name != left_out]
    lines.append(_row(names[-1], figures["overall"], width))
    if cross_view:
        how = (f"tracked without {left_out}, seen in it" if left_out else
               "each camera left out of a track of the others, seen in it")
        lines.append(f"cross-view ({how}):")
        lines += [_row(name, summary, width) for name, summary in cross_view.items()]
    lines += [f"  note: {note}" for note in figures["notes"]]
    return lines
