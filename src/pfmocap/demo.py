"""``pfmocap demo``: the whole system on data shipped in the package, in a few minutes.

A CMU clip (131_01, with CMU's acknowledgement in ``pfmocap/data``) is rendered into a
4-camera ``realistic`` session, the subject is initialised automatically, tracked,
evaluated against the truth, exported, rendered, and summed up in ``report.html``:

    OUT/session/   OUT/result/   OUT/exports/motion.{bvh,c3d,trc,json,glb}   OUT/report.html
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from importlib import resources
from pathlib import Path

from pfmocap import pipeline
from pfmocap.files import atomic_output, check_replaceable

CLIP = "131_01.bvh"


def run_demo(out: str | Path, seconds: float = 2.5, fps: float = 60.0,
             particles: int | None = None, layers: int = 5, overwrite: bool = False,
             starts: int | None = None, polish: int | None = None,
             refine: int | None = None) -> dict:
    """Run every step into ``out`` and return the summary (also printed); ``starts`` and
    ``polish`` of the initialisation default to :mod:`pfmocap.tracking.init`'s,
    ``particles`` and ``refine`` (each frame's last refinement, evaluations) to the
    tracker's."""

    from pfmocap.body import load_body_model
    from pfmocap.evaluate import motion_errors
    from pfmocap.io.exports import export
    from pfmocap.io.results import read_result, write_result
    from pfmocap.io.session import load_session
    from pfmocap.io.subject import write_subject
    from pfmocap.synth.generate import synthesise
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
    from pfmocap.tracking.init import POLISH, STARTS, initialise

    out = _fresh_folder(out, overwrite)
    started = time.perf_counter()
    clip = resources.files("pfmocap").joinpath("data", CLIP)
    with resources.as_file(clip) as clip_path:
        print(f"1/6 rendering {seconds:g} s of {CLIP} into a 4-camera session …", flush=True)
        clip_frames = int(round(seconds * 120))  # the clip's own rate
        session = load_session(synthesise(clip_path, out / "session",
                                          frames=slice(0, clip_frames), fps=fps,
                                          noise="realistic", progress=True))
    model = load_body_model("pca")
    print("2/6 initialising the subject from the session alone …", flush=True)
    subject = initialise(session, model, frames=[0], progress=False,
                         starts=STARTS if starts is None else starts,
                         polish=POLISH if polish is None else polish)
    print("3/6 tracking …", flush=True)
    likelihood = tracking_likelihood(model, subject.shape, session.cameras)
    settings = TrackerSettings(strategy="hierarchical", n_layers=layers)
    if particles is not None:
        settings = replace(settings, n_particles=particles)
    if refine is not None:
        settings = replace(settings, refine_evaluations=refine)
    tracking_started = time.perf_counter()
    result = Tracker(model, subject.shape, likelihood, settings).track(session,
                                                                       subject.initial_state)
    per_frame = (time.perf_counter() - tracking_started) / session.n_frames
    write_result(out / "result", result, subject.shape, model.skeleton.joint_names, "pca",
                 {"tracker": result.settings, "fps": session.fps, "session": str(session.path),
                  "subject": subject.to_json(), "seconds_per_frame": per_frame})
    write_subject(subject, out / "result" / "subject.json")
    print("4/6 evaluating and exporting …", flush=True)
    truth = session.truth
    errors = motion_errors(result.joints, truth["positions"], model.skeleton.joint_names)
    saved = read_result(out / "result")
    skeleton = model.skeleton_for(subject.shape)
    for fmt in ("bvh", "c3d", "trc", "json", "glb"):
        export(saved, skeleton, session.fps, fmt, out / "exports" / f"motion.{fmt}", model)
    print("5/6 rendering overlays and plots …", flush=True)
    pipeline.render(out / "result", out / "session", out / "render", stills=3)
    print("6/6 writing the report …", flush=True)
    pipeline.report(out / "result", out / "session", out / "report.html")
    summary = {"frames": int(session.n_frames), "mpjpe_mm": round(errors["mpjpe_mm"], 1),
               "pa_mpjpe_mm": round(errors["pa_mpjpe_mm"], 1),
               "seconds_per_frame": round(per_frame, 2),
               "initialisation_seconds": round(subject.seconds, 1),
               "total_seconds": round(time.perf_counter() - started, 1),
               "outputs": {"session": str(out / "session"), "result": str(out / "result"),
                           "exports": str(out / "exports"), "report": str(out / "report.html")}}
    _write_summary(out, summary)
    return summary


REAL_FOOTAGE = "pose2sim_demo"


def run_real_demo(out: str | Path, frames: int | None = None, overwrite: bool = False,
                  starts: int = 1, polish: int = 0, particles: int | None = None,
                  refine: int | None = None) -> dict:
    """The whole chain on the shipped real footage (Pose2Sim's demo, 4 cameras, 100 frames),
    each step by the :mod:`pfmocap.pipeline` function that its command runs: import (with
    the segmenter's masks and keypoints), the calibration refined from the keypoints, init,
    track, eval (checks without truth), export, render and report, into ``out``. On real
    footage one start without the polish does as well as the default initialisation
    (issue 26), hence ``starts`` 1 and ``polish`` 0; ``particles`` and ``refine`` default
    to the tracker's. Returns the summary (also printed)."""
    import shutil

    from pfmocap.io.subject import write_subject
    from pfmocap.tracking import TrackerSettings

    tracking = TrackerSettings()
    if particles is not None:
        tracking = replace(tracking, n_particles=particles)
    if refine is not None:
        tracking = replace(tracking, refine_evaluations=refine)
    out = _fresh_folder(out, overwrite)
    started = time.perf_counter()
    footage = resources.files("pfmocap").joinpath("data", REAL_FOOTAGE)
    recording = out / "recording"
    with resources.as_file(footage) as source:  # copied: the session links to its videos
        shutil.copytree(source, recording)
    session, result = out / "session", out / "result"
    subject = out / "subject.json"
    steps = [
        ("importing the footage, with masks and keypoints",
         lambda: pipeline.import_recording(recording, session, frames=(0, frames)), "import"),
        ("refining the calibration from the keypoints",
         lambda: pipeline.refine_calibration(session), "calibration"),
        ("initialising the subject",
         lambda: write_subject(pipeline.initialise(
             session, options=pipeline.InitOptions(starts=starts, polish=polish)), subject),
         "init"),
        ("tracking", lambda: pipeline.track(session, result, subject, tracking,
                                            progress=False), "track"),
        ("checking without truth",
         lambda: pipeline.evaluate(result, session, progress=False).figures, "eval"),
        ("exporting", lambda: [pipeline.export(result, fmt, out / "exports" / f"motion.{fmt}")
                               for fmt in ("bvh", "c3d", "trc", "json", "glb")], "export"),
        ("rendering overlays",
         lambda: pipeline.render(result, session, out / "render", stills=3), "render"),
        ("writing the report",
         lambda: pipeline.report(result, session, out / "report.html"), "report"),
    ]
    timings, outputs = {}, {}
    for k, (what, step, name) in enumerate(steps, 1):
        print(f"{k}/{len(steps)} {what} …", flush=True)
        step_started = time.perf_counter()
        outputs[name] = step()
        timings[name] = round(time.perf_counter() - step_started, 1)
    checks = outputs["eval"]
    settings = json.loads((result / "settings.json").read_text())
    iou = checks["mask_iou"]["per_camera"] if checks and checks.get("mask_iou") else {}
    summary = {"frames": checks["mask_iou"]["frames"] if checks and checks.get("mask_iou")
               else None,
               "seconds_per_frame": round(settings.get("seconds_per_frame", float("nan")), 2),
               "mask_iou_mean": {c: round(v["mean"], 3) for c, v in iou.items()},
               "keypoints_median_px": (round(checks["keypoints"]["overall"]["median_px"], 1)
                                       if checks and checks.get("keypoints") else None),
               "limbs_from_triangulated_keypoints_mm": (
                   round(checks["triangulated"]["limbs"]["median_mm"], 1)
                   if checks and checks.get("triangulated")
                   and checks["triangulated"]["limbs"]["compared"] else None),
               "limb_landmarks_from_triangulated_keypoints_mm": (
                   round(checks["triangulated"]["landmarks"]["limbs"]["median_mm"], 1)
                   if checks and checks.get("triangulated")
                   and checks["triangulated"]["landmarks"]["limbs"]["compared"] else None),
               "step_seconds": timings,
               "total_seconds": round(time.perf_counter() - started, 1),
               "outputs": {"session": str(session), "result": str(result),
                           "exports": str(out / "exports"), "report": str(out / "report.html")}}
    _write_summary(out, summary)
    return summary


def _write_summary(out: Path, summary: dict) -> None:
    """Print the demo's summary and keep it as ``demo.json``, the folder's mark."""
    text = json.dumps(summary, indent=2)
    print(text)
    with atomic_output(out / "demo.json") as temporary:
        temporary.write_text(text + "\n")


#: what marks a demo's folder (its summary, written last; a demo stopped half-way has its
#: session at least)
DEMO_MARKS = ("demo.json", "session/session.toml")


def _fresh_folder(out: str | Path, overwrite: bool) -> Path:
    """``out``, emptied if ``overwrite`` and a demo's folder; refused otherwise."""
    import shutil

    out = check_replaceable(out, "demo", DEMO_MARKS, overwrite)
    if out.exists():
        shutil.rmtree(out)
    return out
