"""The whole chain, stage by stage, as functions: what the ``pfmocap`` commands run.

    from pfmocap import pipeline

    session = pipeline.import_recording("recording/", "session/")  # and its masks
    subject = pipeline.initialise("session/")                        # shape and first pose
    run = pipeline.track("session/", "result/", subject)             # checkpointed
    print(pipeline.evaluate("result/", "session/").figures["mask_iou"]["overall"])
    pipeline.export("result/", "bvh")
    pipeline.report("result/", "session/")

Each stage reads and writes the files of the one before (session folders, subject.json,
result folders), so a stage can be run again, or from the command line, alone. ``track``
keeps its work in progress beside its result (RESULT.partial/: the subject and
checkpoints) and carries on where it stopped when run again with the same inputs.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from pfmocap.errors import InputError
from pfmocap.files import check_output_file, check_replaceable
from pfmocap.io.exports import FORMATS
from pfmocap.io.results import RESULT_MARKS
from pfmocap.likelihood.protocol import MAX_LEVEL, TRACKING_LEVEL
from pfmocap.tracking.tracker import TrackerSettings

CHECKPOINT_EVERY = 10  # frames between the checkpoints of track
EXPORT_FORMATS = (*FORMATS, "mot", "blend")  # the writers', OpenSim's IK, Blender's scene
PathLike = str | os.PathLike


def import_recording(recording: PathLike, out: PathLike, calibration: PathLike | None = None,
                     frames: tuple[int, int | None] = (0, None), fps: float | None = None,
                     overwrite: bool = False, masks: str | None = "segmenter") -> Path:
    """The session folder ``out`` of a recording (:mod:`pfmocap.io.recording`), with its
    foreground masks by ``masks``' method (None: none yet); its path."""
    from pfmocap.io.recording import import_recording as write_session

    path = write_session(recording, out, calibration, frames, fps, overwrite)
    if masks is not None:
        make_masks(path, masks)
    return path


def make_masks(session, method: str = "segmenter", overwrite: bool = False,
               frames: range | None = None):
    """SESSION/masks/ of a session (folder, or loaded) by ``method`` (:mod:`pfmocap.masks`);
    the masks' report."""
    from pfmocap.io.session import Session, load_session
    from pfmocap.masks import make_masks as write_masks

    session = session if isinstance(session, Session) else load_session(session)
    return write_masks(session, method, overwrite=overwrite, frames=frames)


@dataclass(frozen=True)
class InitOptions:
    """How :func:`initialise` searches: particles and layers of each search, independent
    ``starts`` (the best-scoring kept) and the last ``polish`` (evaluations; None: the
    defaults of :mod:`pfmocap.tracking.init`)."""

    n_particles: int = 300
    n_layers: int = 8
    seed: int = 0
    starts: int | None = None
    polish: int | None = None
    keypoints: bool = True


def initialise(session, model="pca", frames: range | None = None,
               options: InitOptions = InitOptions(), progress: bool = True):
    """The subject (:class:`pfmocap.tracking.init.InitialisationResult`: shape and first pose) of a
    session (folder, or loaded) on ``frames`` (default the first), by ``model`` (a name or
    a body model)."""
    from pfmocap.body import load_body_model
    from pfmocap.io.session import Session, load_session
    from pfmocap.tracking.init import POLISH, STARTS
    from pfmocap.tracking.init import initialise as find_subject

    session = session if isinstance(session, Session) else load_session(session)
    model = load_body_model(model) if isinstance(model, str) else model
    return find_subject(session, model, frames=range(1) if frames is None else frames,
                        n_particles=options.n_particles, n_layers=options.n_layers,
                        seed=options.seed, progress=progress,
                        starts=STARTS if options.starts is None else options.starts,
                        polish=POLISH if options.polish is None else options.polish,
                        keypoints=options.keypoints)


@dataclass
class TrackRun:
    """What :func:`track` did: the result folder, its frames, the seconds tracking took,
    the frames where the tracker recovered, and the frame it resumed after (or None)."""

    path: Path
    frames: int
    seconds: float
    recoveries: list[int] = field(default_factory=list)
    resumed_after: int | None = None
    #: what the track says of its cameras (:func:`pfmocap.checks.camera_notes`)
    notes: list[str] = field(default_factory=list)
    #: seconds in each step of the frames this run tracked (:data:`pfmocap.tracking.STEPS`)
    seconds_by_step: dict[str, float] = field(default_factory=dict)


def track(session: PathLike, out: PathLike, subject=None,
          settings: TrackerSettings | None = None, level: int = TRACKING_LEVEL,
          frames: range | None = None, leave_out: str | None = None, smooth: bool = False,
          overwrite: bool = False, progress: bool = True) -> TrackRun:
    """Track the subject (an :class:`~pfmocap.tracking.init.InitialisationResult`, a
    subject.json, or None: initialised on the first tracked frame with the tracker's
    particles, layers and seed) with ``settings`` (default: :class:`TrackerSettings`'s)
    through the session folder's ``frames`` (default all) into the result folder ``out``,
    with the likelihood at pyramid ``level``; without camera ``leave_out`` if given. A
    subject initialised on other frames has its pose found at the first tracked frame.
    Run again with the same inputs, an interrupted track carries on from its last
    checkpoint, its subject kept."""
    from pfmocap.checks import camera_notes
    from pfmocap.io.results import write_result
    from pfmocap.io.session import load_session
    from pfmocap.likelihood.silhouette_edge import extra_levels
    from pfmocap.tracking import Tracker, tracking_likelihood
    from pfmocap.tracking.collectors import CameraAgreement, CamerasSeen

    settings = TrackerSettings() if settings is None else settings
    check_track_settings(settings, level)
    loaded = load_session(session)
    if leave_out is not None:
        from pfmocap.checks import session_without

        loaded = session_without(loaded, leave_out)
    frames = range(loaded.n_frames) if frames is None else frames
    out = check_replaceable(out, "result", RESULT_MARKS, overwrite)
    work = _WorkInProgress(out, {"session": str(Path(session).resolve()),
                                 "frames": [frames.start, frames.stop],
                                 "settings": asdict(settings), "level": level,
                                 "subject": _subject_source(subject),
                                 "leave_out": leave_out})
    subject, model, start = work.subject() or work.keep(
        *_subject_and_start(subject, loaded, frames[0], settings))
    likelihood = tracking_likelihood(model, subject.shape, loaded.cameras, level)
    levels = [level + extra for extra in extra_levels(loaded.cameras)]
    tracker = Tracker(model, subject.shape, likelihood, settings,
                      collectors=[CamerasSeen(),
                                  CameraAgreement(model, subject.shape, loaded.cameras, levels)])
    resume = work.checkpoint()
    if resume is not None:
        print(f"resuming after frame {resume.done} of {len(frames)} ({work.checkpoint_file})")

    def save(state):
        if state.done % CHECKPOINT_EVERY == 0 and state.done < len(frames):
            state.save(work.checkpoint_file)

    started = time.perf_counter()
    result = tracker.track(loaded, start, frames, progress=progress, resume=resume,
                           on_frame=save)
    seconds = time.perf_counter() - started
    if smooth:
        from pfmocap.tracking.smoothing import smooth_result

        result = smooth_result(result, tracker.skeleton, loaded.fps)
    notes = camera_notes(result.frames, loaded.cameras.names,
                         result.extra.get("cameras_seen"), result.extra.get("camera_iou"))
    path = write_result(out, result, subject.shape, model.skeleton.joint_names, model.name,
                        {"tracker": result.settings, "camera_notes": notes,
                         "likelihood": {"kind": likelihood.kind, "level": level,
                                        "keypoints": bool(settings.keypoints
                                                          and loaded.keypoints is not None)},
                         "session": str(Path(session).resolve()),
                         "cameras": loaded.cameras.names, "left_out_camera": leave_out,
                         "subject": subject.to_json(), "seconds": seconds, "fps": loaded.fps,
                         "seconds_per_frame": seconds / len(frames),
                         "seconds_by_step": {k: round(v, 3) for k, v in result.seconds.items()}},
                        overwrite=overwrite)
    return TrackRun(path, len(frames), seconds, list(result.recoveries),
                    None if resume is None else resume.done, notes, dict(result.seconds))


class _WorkInProgress:
    """A track's work in progress beside its result (RESULT.partial/): the inputs it was
    started with, the subject and its start, and checkpoints, so that a run interrupted
    carries on when run again with the same inputs, initialisation included."""

    def __init__(self, out: Path, inputs: dict) -> None:
        self.folder = out.with_name(out.name + ".partial")
        self.checkpoint_file = self.folder / "checkpoint.npz"
        self.inputs_file, self.subject_file = self.folder / "run.json", self.folder / "subject.json"
        self.inputs = json.dumps(inputs, sort_keys=True)
        self.carried_on = (self.inputs_file.is_file() and self.subject_file.is_file()
                           and self.inputs_file.read_text() == self.inputs)

    def subject(self):
        """(subject, model, start) kept by an interrupted run of the same inputs, or None."""
        if not self.carried_on:
            return None
        from pfmocap.body import load_body_model
        from pfmocap.io.subject import read_subject

        try:
            subject = read_subject(self.subject_file)
            start = subject.frame_states[json.loads(self.inputs)["frames"][0]]
        except (InputError, KeyError) as error:  # damaged: the work starts afresh
            print(f"{self.subject_file}: {error!s:.200}; starting afresh", file=sys.stderr)
            self.carried_on = False
            return None
        return subject, load_body_model(subject.model), start

    def keep(self, subject, model, start):
        """A fresh start: earlier work removed, the subject and the inputs kept."""
        from pfmocap.io.subject import write_subject

        if self.folder.exists():
            shutil.rmtree(self.folder)
        self.folder.mkdir(parents=True)
        write_subject(subject, self.subject_file)
        self.inputs_file.write_text(self.inputs)
        return subject, model, start

    def checkpoint(self):
        """The tracker's state at the last checkpoint of an interrupted run, or None; a
        damaged checkpoint is said so and set aside (checkpoint.damaged.npz), and the track
        starts again from its first frame."""
        if not (self.carried_on and self.checkpoint_file.is_file()):
            return None
        from pfmocap.tracking.tracker import TrackState

        try:
            return TrackState.load(self.checkpoint_file)
        except InputError as error:
            aside = self.checkpoint_file.with_name("checkpoint.damaged.npz")
            self.checkpoint_file.replace(aside)
            print(f"{error}; set aside as {aside}, tracking from the first frame again",
                  file=sys.stderr)
            return None


def _subject_and_start(subject, session, first: int, settings: TrackerSettings):
    """(subject, body model, state at frame ``first``) of a subject given (or None:
    initialised there with the tracker's particles, layers and seed); a subject known at
    other frames has its pose found at ``first``, its shape kept."""
    from pfmocap.body import load_body_model
    from pfmocap.io.subject import read_subject
    from pfmocap.tracking.init import InitialisationResult, find_pose

    if subject is None:
        model = load_body_model("pca")
        subject = initialise(session, model, range(first, first + 1),
                             InitOptions(settings.n_particles, settings.n_layers,
                                         settings.seed, keypoints=settings.keypoints))
    else:
        if not isinstance(subject, InitialisationResult):
            subject = read_subject(subject)
        model = load_body_model(subject.model)
    start = subject.frame_states.get(first)
    if start is None:
        known = ", ".join(str(t) for t in sorted(subject.frame_states)) or "unknown"
        print(f"the subject was initialised on frame {known}, not {first}: finding its pose "
              f"at frame {first} (shape kept)", flush=True)
        start = find_pose(session, model, subject.shape, first, seed=settings.seed,
                          keypoints=settings.keypoints)
        subject.frame_states[first] = start
    return subject, model, start


def check_track_settings(settings: TrackerSettings, level: int) -> None:
    """An InputError for a pyramid level, refinement or heading check out of range, or
    coupling layers asked of a strategy that has none."""
    if not 0 <= level <= MAX_LEVEL:
        raise InputError(f"--level is a pyramid level from 0 to {MAX_LEVEL}, got {level}")
    if settings.refine_evaluations < 0:
        raise InputError(f"--refine is a number of evaluations (0: none), got "
                         f"{settings.refine_evaluations}")
    if settings.heading_check < 0:
        raise InputError(f"--heading-check is a number of frames (0: never), got "
                         f"{settings.heading_check}")
    if settings.coupling_layers > 0 and settings.strategy != "hierarchical":
        raise InputError(f"--coupling-layers {settings.coupling_layers}: coupling layers "
                         f"follow the hierarchical strategy's groups, not "
                         f"--strategy {settings.strategy}")


def _subject_source(subject) -> str | None:
    """What identifies the subject a track started from: its file's digest, or its JSON."""
    from pfmocap.tracking.init import InitialisationResult

    if subject is None:
        return None
    if isinstance(subject, InitialisationResult):
        return hashlib.sha256(json.dumps(subject.to_json(), sort_keys=True).encode()
                              ).hexdigest()
    path = Path(subject)
    return hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else str(subject)


@dataclass
class Evaluation:
    """:func:`evaluate`'s figures (what ``pfmocap eval --json`` prints) and its lines of
    text (what ``pfmocap eval`` prints)."""

    figures: dict
    lines: list[str]


def evaluate(result: PathLike, session: PathLike, cross_view: bool = False,
             progress: bool = True) -> Evaluation:
    """A result checked against its session: the truth's errors where it has one; the
    model's silhouette against each mask (IoU; for a result tracked without a camera, the
    IoU there as the cross-view figure; ``cross_view``: tracked once without each camera
    first); keypoint reprojection and the joints triangulated from the keypoints."""
    from pfmocap import checks
    from pfmocap.evaluate import motion_errors
    from pfmocap.io.results import read_result
    from pfmocap.io.session import load_session

    saved = read_result(result)
    loaded = load_session(session)
    truth = loaded.truth
    if truth is None and not loaded.has_masks:
        raise InputError(f"{session}: the session has neither truth.npz nor masks/ to "
                         f"check the result against (make masks with `pfmocap masks "
                         f"{session}`)")
    frames = saved.arrays["frames"]
    figures: dict = {"frames": int(len(frames))}
    lines: list[str] = []
    if truth is not None:
        if frames.max() >= len(truth["positions"]):
            raise InputError(f"{result} has frames beyond the truth of {session}")
        names = [str(n) for n in truth["joint_names"]]
        if names != saved.joint_names:
            raise InputError("the result and the truth name their joints differently")
        errors = motion_errors(saved.joints, truth["positions"][frames], names)
        figures.update({k: v for k, v in errors.items() if k != "per_frame_mm"})
        lines.append(f"{errors['frames']} frames: MPJPE {errors['mpjpe_mm']:.1f} mm, "
                     f"PA-MPJPE {errors['pa_mpjpe_mm']:.1f} mm, "
                     f"{errors['frames_over_100mm']} frames over 100 mm")
        lines += [f"  {joint:12s} {value:6.1f} mm"
                  for joint, value in errors["per_joint_mm"].items()]
    camera_notes = [str(n) for n in saved.settings.get("camera_notes") or []]
    if camera_notes:
        figures["camera_notes"] = camera_notes
        lines += [f"warning: {note}" for note in camera_notes]
    left_out = checks.left_out_camera(saved)
    if cross_view and left_out is not None:
        raise InputError(f"{result} was tracked without {left_out}: its IoU there is "
                         f"already the cross-view figure (--cross-view is for results "
                         f"tracked with every camera)")
    if left_out is not None and left_out not in loaded.cameras.names:
        raise InputError(f"{result} was tracked without camera {left_out!r}, which "
                         f"{session} does not have ({loaded.cameras.names})")
    if loaded.has_masks:
        agreement = checks.result_agreement(saved, loaded)
        views = checks.cross_view(saved, loaded, progress=progress) if cross_view else None
        figures["mask_iou"] = checks.iou_figures(agreement, left_out, views)
        lines += checks.iou_table(figures["mask_iou"])
    else:
        figures["mask_iou"] = None
        lines.append(f"mask IoU: {session} has no masks/ (`pfmocap masks` makes them)")
    figures["keypoints"] = checks.keypoint_reprojection(saved, loaded)
    if figures["keypoints"] is None:
        lines.append(f"keypoint reprojection: {session} has no 2D keypoints "
                     "(`pfmocap keypoints` detects them)")
    else:
        lines += checks.keypoint_table(figures["keypoints"])
    figures["triangulated"] = checks.keypoint_triangulation(saved, loaded)
    if figures["triangulated"] is not None:
        lines += checks.triangulation_table(figures["triangulated"])
    return Evaluation(figures, lines)


def export(result: PathLike, fmt: str, out: PathLike | None = None,
           fps: float | None = None, units: str = "m",
           session: PathLike | None = None) -> Path:
    """The result folder's motion as ``fmt`` (:data:`EXPORT_FORMATS`) at ``out`` (default
    RESULT/motion.FMT); ``fps`` where the result records none; ``units`` the TRC's ("m"
    or "mm"). "mot" is OpenSim's inverse kinematics (:mod:`pfmocap.osim`); "blend" a
    Blender scene (:mod:`pfmocap.io.blend`), with ``session``'s cameras and pictures."""
    from pfmocap.io.exports import export as write_export

    if fmt not in EXPORT_FORMATS:
        raise InputError(f"unknown export format {fmt!r}; choose one of "
                         f"{', '.join(EXPORT_FORMATS)}")
    if out:
        check_output_file(out, f"motion.{fmt}")
    saved, model, fps = _result_and_model(result, fps)
    out = Path(out) if out else Path(result) / f"motion.{fmt}"
    if fmt == "mot":
        from pfmocap.osim.kinematics import inverse_kinematics_mot

        return inverse_kinematics_mot(saved, model, fps, out)
    if fmt == "blend":
        from pfmocap.io.blend import write_blend
        from pfmocap.io.session import load_session

        return write_blend(out, saved, model, fps,
                           load_session(session) if session is not None else None)
    skeleton = model.skeleton_for(saved.arrays["shape"])
    return write_export(saved, skeleton, fps, fmt, out, model, units=units)


def _result_and_model(result: PathLike, fps: float | None = None):
    """A result folder, its body model and its frame rate (``fps`` where it records
    none)."""
    from pfmocap.body import load_body_model
    from pfmocap.io.results import read_result

    saved = read_result(result)
    fps = fps or saved.settings.get("fps")
    if not fps:
        raise InputError(f"{result} records no frame rate: pass --fps")
    return saved, load_body_model(str(saved.arrays["model"])), float(fps)


def opensim(result: PathLike, out: PathLike, session: PathLike | None = None,
            overwrite: bool = False) -> dict:
    """Scale the shipped OpenSim model to the result's subject and run OpenSim's IK into
    the folder ``out``; with a ``session`` that has its truth, the truth's motion too
    (``out``/truth) and the flexions' RMS differences (``out``/against_truth.json). The
    summary (also written as ``out``/summary.json)."""
    from types import SimpleNamespace

    import numpy as np

    from pfmocap.files import atomic_output
    from pfmocap.io.session import load_session
    from pfmocap.osim.kinematics import angles_against, opensim_folder

    saved, model, fps = _result_and_model(result)
    run = opensim_folder(saved, model, fps, out, overwrite)
    summary = {"out": str(run.out), "frames": int(len(run.rms_error)),
               "marker_rms_mm_median": round(float(np.median(run.rms_error)) * 1000, 1),
               "marker_rms_mm_max": round(float(np.max(run.rms_error)) * 1000, 1),
               "marker_max_mm": round(float(np.max(run.max_error)) * 1000, 1),
               "scale_factors": {k: round(v, 3) for k, v in run.scale_factors.items()}}
    truth = load_session(session).truth if session is not None else None
    if truth is not None:
        from pfmocap.body import load_body_model

        frames = np.asarray(saved.arrays["frames"], dtype=int)
        true = SimpleNamespace(path=Path(session) / "truth.npz", arrays={
            "shape": truth["shape"], "states": truth["states"][frames]})
        reference = opensim_folder(true, load_body_model(str(truth["model"])), fps,
                                   run.out / "truth", overwrite=True)
        summary["against_truth_deg"] = {k: round(v, 2) for k, v in
                                        angles_against(run, reference).items()}
    with atomic_output(run.out / "summary.json") as temporary:
        temporary.write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def render(result: PathLike, session: PathLike, out: PathLike, stills: int = 4,
           video: bool = False) -> list[Path]:
    """Overlay stills (and with ``video`` an MP4) of the result on the session's cameras,
    its 3D skeleton and diagnostics plot, into the folder ``out``; the paths written."""
    from pfmocap.io.results import read_result
    from pfmocap.io.session import load_session
    from pfmocap.report.pictures import render_pictures

    return render_pictures(read_result(result), load_session(session), Path(out), stills,
                           video)


def report(result: PathLike, session: PathLike, out: PathLike | None = None) -> Path:
    """The self-contained report.html of a result (default RESULT/report.html)."""
    from pfmocap.report.page import write_result_report

    if out is not None:
        check_output_file(out, "report.html")
    return write_result_report(result, session, out)


def refine_calibration(session: PathLike, out: PathLike | None = None):
    """The session's cameras refined from its keypoints (:mod:`pfmocap.calibrate.person`),
    written to ``out`` (default: the session's calibration.toml, the one it started from
    kept once as calibration.unrefined.toml; cameras the session does not use kept).
    Returns (the refinement, the file written, the kept file or None)."""
    from pfmocap.calibrate.person import keypoint_pixels, refine_extrinsics
    from pfmocap.geometry.camera import CameraRig
    from pfmocap.io.calibration import read_calibration_toml, write_calibration_toml
    from pfmocap.io.session import load_session

    loaded = load_session(session)
    if loaded.keypoints is None:
        raise InputError(f"{loaded.path}: no keypoints.npz to refine the calibration with "
                         f"(make them with `pfmocap keypoints {loaded.path}`)")
    calibration = loaded.path / "calibration.toml"
    if not calibration.is_file():
        raise InputError(f"{loaded.path}: only a session folder's calibration.toml can be "
                         "refined")
    refined = refine_extrinsics(list(loaded.cameras), keypoint_pixels(loaded.keypoints))
    by_name = {camera.name: camera for camera in refined.cameras}
    whole = read_calibration_toml(calibration)
    rig = CameraRig([by_name.get(camera.name, camera) for camera in whole])
    kept = None
    if out is None:
        out, kept = calibration, loaded.path / "calibration.unrefined.toml"
        if kept.exists():
            kept = None
        else:
            shutil.copy2(calibration, kept)
    write_calibration_toml(rig, Path(out), {"adjusted": True, "refined_from": "keypoints"})
    return refined, Path(out), kept


__all__ = ["Evaluation", "InitOptions", "TrackRun", "check_track_settings", "evaluate",
           "export", "import_recording", "initialise", "make_masks", "refine_calibration",
           "render", "report", "track"]
