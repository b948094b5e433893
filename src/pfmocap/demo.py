"""``pfmocap demo``: the whole system on data shipped in the package, in a few minutes.

A CMU clip (131_01, with CMU's acknowledgement in ``pfmocap/data``) is rendered into a
4-camera ``realistic`` session, the subject is initialised automatically, tracked,
evaluated against the truth, exported, rendered, and summed up in ``report.html``:

    OUT/session/   OUT/result/   OUT/exports/motion.{bvh,c3d,trc,json,glb}   OUT/report.html
"""

from __future__ import annotations

import json
import time
from importlib import resources
from pathlib import Path

CLIP = "131_01.bvh"


def run_demo(out: str | Path, seconds: float = 2.5, fps: float = 60.0, particles: int = 300,
             layers: int = 5, overwrite: bool = False, starts: int | None = None,
             polish: int | None = None) -> dict:
    """Run every step into ``out`` and return the summary (also printed); ``starts`` and
    ``polish`` of the initialisation default to :mod:`pfmocap.tracking.init`'s."""
    import shutil

    from pfmocap.body import load_body_model
    from pfmocap.errors import InputError
    from pfmocap.evaluate import motion_errors
    from pfmocap.io.exports import export
    from pfmocap.io.results import read_result, write_result
    from pfmocap.io.session import load_session
    from pfmocap.synth.generate import synthesise
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
    from pfmocap.tracking.init import POLISH, STARTS, initialise, write_subject

    out = Path(out)
    if out.exists():
        if not overwrite:
            raise InputError(f"{out} already exists (choose another --out, or --overwrite)")
        shutil.rmtree(out)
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
    settings = TrackerSettings(strategy="hierarchical", n_particles=particles, n_layers=layers)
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
    from pfmocap import cli

    cli.main(["render", str(out / "result"), str(out / "session"), "--out",
              str(out / "render"), "--stills", "3"])
    print("6/6 writing the report …", flush=True)
    cli.main(["report", str(out / "result"), str(out / "session"), "--out",
              str(out / "report.html")])
    summary = {"frames": int(session.n_frames), "mpjpe_mm": round(errors["mpjpe_mm"], 1),
               "pa_mpjpe_mm": round(errors["pa_mpjpe_mm"], 1),
               "seconds_per_frame": round(per_frame, 2),
               "initialisation_seconds": round(subject.seconds, 1),
               "total_seconds": round(time.perf_counter() - started, 1),
               "outputs": {"session": str(out / "session"), "result": str(out / "result"),
                           "exports": str(out / "exports"), "report": str(out / "report.html")}}
    print(json.dumps(summary, indent=2))
    return summary
