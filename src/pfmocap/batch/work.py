"""One take of a batch, import to report, each step skipped where its output is whole
(written under a temporary name and renamed, so that a whole output means a finished
step): OUT/session/ (recordings only), subject.json, result/ (the tracker resumes from its
checkpoint), eval.json, the exports beside the result, report.html."""

from __future__ import annotations

import json
import time
from pathlib import Path

from pfmocap.errors import InputError
from pfmocap.files import atomic_output

#: the columns of batch.csv, in order
COLUMNS = ("take", "status", "frames", "seconds", "seconds_per_frame", "mpjpe_mm",
           "pa_mpjpe_mm", "mask_iou_mean", "limbs_triangulated_mm", "camera_notes",
           "report", "error")


def _settings(options: dict):
    from pfmocap.pipeline import InitOptions, check_track_settings
    from pfmocap.tracking import TRACKING_LEVEL, TrackerSettings

    track = dict(options.get("track", {}))
    level = int(track.pop("level", TRACKING_LEVEL))
    frames = track.pop("frames", None)
    try:
        settings = TrackerSettings(**track)
        init = InitOptions(**{"seed": settings.seed, **options.get("init", {})})
    except TypeError as error:
        raise InputError(f"batch options: {error}") from None
    check_track_settings(settings, level)
    return settings, init, level, frames


def _frames(text: str | None, n_frames: int) -> range | None:
    if text is None:
        return None
    from pfmocap.io.recording import parse_frame_range

    start, stop = parse_frame_range(str(text))
    stop = n_frames if stop is None else min(stop, n_frames)
    if not 0 <= start < stop:
        raise InputError(f"batch options: frames {text!r} select nothing of the "
                         f"{n_frames} frames")
    return range(start, stop)


def _session(take, out: Path, options: dict) -> Path:
    """The take's session: the take itself, or its recording imported into OUT/session."""
    from pfmocap import pipeline

    if take.is_session:
        return take.path
    session = out / "session"
    if not (session / "session.toml").is_file():
        pipeline.import_recording(take.path, session, masks=None)
    if not (session / "masks").is_dir():
        pipeline.make_masks(session, options.get("masks", "segmenter"))
    return session


def process_take(take, out: str | Path, threads: int | None = None) -> dict:
    """Run (or finish) one take into the folder ``out``; its row of batch.csv."""
    from pfmocap import pipeline
    from pfmocap.io.results import read_result
    from pfmocap.io.session import load_session
    from pfmocap.io.subject import write_subject

    if threads is not None:
        import cv2
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        cv2.setNumThreads(int(threads))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    started, did = time.perf_counter(), []
    options = take.options
    settings, init, level, frames_text = _settings(options)
    session = _session(take, out, options)
    frames = _frames(frames_text, load_session(session).n_frames)
    subject = out / "subject.json"
    if not subject.is_file():
        found = pipeline.initialise(session, options.get("model", "pca"),
                                    None if frames is None else range(frames.start,
                                                                      frames.start + 1),
                                    init, progress=False)
        write_subject(found, subject)
        did.append("init")
    result = out / "result"
    if not (result / "tracking.npz").is_file():
        pipeline.track(session, result, subject, settings, level, frames, progress=False)
        did.append("track")
    figures_path = out / "eval.json"
    if not figures_path.is_file():
        figures = pipeline.evaluate(result, session, progress=False).figures
        with atomic_output(figures_path) as temporary:
            temporary.write_text(json.dumps(figures, indent=2, default=str))
        did.append("eval")
    for fmt in options.get("exports", ["bvh"]):
        if not (result / f"motion.{fmt}").is_file():
            pipeline.export(result, fmt)
            did.append(f"export {fmt}")
    report = out / "report.html"
    if not report.is_file():
        pipeline.report(result, session, report)
        did.append("report")
    row = _row(take.name, read_result(result), json.loads(figures_path.read_text()))
    row.update(status="done" if did else "skipped", report=report.relative_to(out).as_posix(),
               seconds=round(time.perf_counter() - started, 2))
    return row


def _row(name: str, saved, figures: dict) -> dict:
    """batch.csv's figures of a finished take."""
    iou = (figures.get("mask_iou") or {}).get("overall") or {}
    limbs = ((figures.get("triangulated") or {}).get("limbs") or {})
    return {"take": name, "frames": len(saved.arrays["frames"]),
            "seconds_per_frame": saved.settings.get("seconds_per_frame"),
            "mpjpe_mm": figures.get("mpjpe_mm"), "pa_mpjpe_mm": figures.get("pa_mpjpe_mm"),
            "mask_iou_mean": iou.get("mean"),
            "limbs_triangulated_mm": limbs.get("median_mm"),
            "camera_notes": " | ".join(saved.settings.get("camera_notes") or []),
            "error": ""}


def failed_row(name: str, error: BaseException) -> dict:
    """batch.csv's row of a take that failed: the error's message (a PfmocapError's is
    the user's; any other is named by its type)."""
    from pfmocap.errors import PfmocapError

    message = str(error) if isinstance(error, PfmocapError) else \
        f"{type(error).__name__}: {error}"
    return {"take": name, "status": "failed", "error": message}

