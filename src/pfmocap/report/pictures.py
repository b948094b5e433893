"""A result's pictures: overlay stills (and an MP4) of the tracked model on every camera,
the 3D skeleton animation and the diagnostics plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def truth_joints(saved, truth) -> np.ndarray | None:
    """The truth's joint positions at the result's frames, or None where the session has
    no truth or names its joints differently."""
    if truth is None or [str(n) for n in truth["joint_names"]] != saved.joint_names:
        return None
    return truth["positions"][saved.arrays["frames"]]


def render_pictures(saved, session, out: Path, stills: int, video: bool) -> list[Path]:
    """Overlay stills (``stills`` frames evenly spread; and an MP4 of every frame with
    ``video``), ``skeleton3d.html`` and ``diagnostics.png`` of a read result ``saved``
    (:func:`pfmocap.io.results.read_result`) on its ``session``, into ``out``; the paths
    written."""
    from pfmocap.body import load_body_model
    from pfmocap.evaluate import joint_errors_mm
    from pfmocap.files import atomic_output
    from pfmocap.report.html import motion_figure
    from pfmocap.report.overlay import FOUND, TRUE, overlay_frame, write_mp4, write_png
    from pfmocap.report.plots import plot_diagnostics

    model = load_body_model(str(saved.arrays["model"]))
    shape, states, frames = saved.arrays["shape"], saved.arrays["states"], saved.arrays["frames"]
    truth = session.truth
    truth_model = load_body_model(str(truth["model"])) if truth is not None else None

    def surfaces(k: int):
        found = [(model.vertices(shape, states[k:k + 1])[0], model.faces, FOUND)]
        if truth_model is not None:
            t = int(frames[k])
            found.append((truth_model.vertices(truth["shape"], truth["states"][t:t + 1])[0],
                          truth_model.faces, TRUE))
        return found

    picks = np.unique(np.linspace(0, len(frames) - 1, max(stills, 1)).astype(int))
    written = [write_png(out / f"overlay_{int(frames[k]):06d}.png",
                         overlay_frame(session, int(frames[k]), surfaces(k))) for k in picks]
    if video:
        written.append(write_mp4(out / "overlay.mp4",
                                 [overlay_frame(session, int(t), surfaces(k))
                                  for k, t in enumerate(frames)], session.fps))
    true_joints = truth_joints(saved, truth)
    errors = None if true_joints is None else joint_errors_mm(saved.joints, true_joints)
    figure = motion_figure(saved.joints, model.skeleton.parents, session.fps, true_joints)
    with atomic_output(out / "skeleton3d.html") as temporary:  # the 3D skeleton animation
        figure.write_html(str(temporary), include_plotlyjs=True, full_html=True)
    written.append(out / "skeleton3d.html")
    written.append(plot_diagnostics(out / "diagnostics.png", frames,
                                    saved.arrays["log_likelihood"], saved.arrays["ess"],
                                    saved.arrays["spread_mm"],
                                    saved.settings.get("tracker", {}).get("n_particles"),
                                    errors, saved.joint_names))
    return written
