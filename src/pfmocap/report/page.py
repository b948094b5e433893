"""report.html of a result: its summary, the checks without truth (mask IoU, keypoints),
the truth's errors where there is one, overlay stills and the 3D view, in one file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_result_report(result: str | os.PathLike, session: str | os.PathLike,
                        out: str | os.PathLike | None = None) -> Path:
    """The self-contained page of the result folder ``result`` tracked on ``session``,
    written to ``out`` (default RESULT/report.html); its path."""
    from pfmocap import checks
    from pfmocap.body import load_body_model
    from pfmocap.evaluate import motion_errors
    from pfmocap.io.results import read_result
    from pfmocap.io.session import load_session
    from pfmocap.report.html import (
        Section,
        iou_section,
        keypoint_section,
        motion_figure,
        write_report,
    )
    from pfmocap.report.pictures import render_pictures, truth_joints
    from pfmocap.report.plots import plot_mask_iou

    saved = read_result(result)
    loaded = load_session(session)
    summary = _summary(saved, loaded)
    true_joints = truth_joints(saved, loaded.truth)
    if true_joints is not None:
        errors = motion_errors(saved.joints, true_joints, saved.joint_names)
        summary.update({"MPJPE (mm)": f"{errors['mpjpe_mm']:.1f}",
                        "PA-MPJPE (mm)": f"{errors['pa_mpjpe_mm']:.1f}",
                        "frames over 100 mm": errors["frames_over_100mm"]})
    left_out = checks.left_out_camera(saved)
    if left_out is not None:
        summary["left out of the tracking"] = left_out
        if left_out not in loaded.cameras.names:
            left_out = None  # another session's camera: nothing to check it in here
    frames = saved.arrays["frames"]
    with tempfile.TemporaryDirectory() as folder:
        pictures = render_pictures(saved, loaded, Path(folder), 2, False)
        if loaded.has_masks:
            agreement = checks.result_agreement(saved, loaded)
            figures = checks.iou_figures(agreement, left_out)
            plot = plot_mask_iou(Path(folder) / "mask_iou.png", frames, agreement.iou,
                                 agreement.cameras, figures["threshold"], left_out)
            sections = [iou_section(figures, plot)]
            for name, part in (("mask IoU, mean", figures["overall"]),
                               (f"cross-view IoU in {left_out}, mean",
                                (figures["cross_view"] or {}).get(left_out))):
                if part is not None and part["mean"] is not None:
                    summary[name] = f"{part['mean']:.3f}"
        else:
            sections = [Section("Mask agreement", notes=[
                f"{loaded.path} has no masks/ to check the result against "
                f"(`pfmocap masks` makes them)."])]
        camera_notes = saved.settings.get("camera_notes")
        if camera_notes:  # what the track said of its cameras: dropped frames, disagreement
            sections.insert(0, Section("Cameras", notes=[str(n) for n in camera_notes]))
            summary["camera warnings"] = len(camera_notes)
        reprojection = checks.keypoint_reprojection(saved, loaded)
        if reprojection is not None:
            triangulated = checks.keypoint_triangulation(saved, loaded)
            sections.append(keypoint_section(reprojection, triangulated))
            if triangulated and triangulated["limbs"]["compared"]:
                summary["limbs from the triangulated keypoints, median (mm)"] = (
                    f"{triangulated['limbs']['median_mm']:.1f} as joints, "
                    f"{triangulated['landmarks']['limbs']['median_mm']:.1f} as landmarks")
        parents = load_body_model(str(saved.arrays["model"])).skeleton.parents
        figure = motion_figure(saved.joints, parents, loaded.fps, true_joints)
        out = Path(out) if out else Path(result) / "report.html"
        title = (f"pfmocap: session {loaded.path.resolve().name}, "
                 f"result {Path(result).resolve().name}")
        return write_report(out, title, summary,
                            [p for p in pictures if p.suffix == ".png"], figure, sections)


def _summary(saved, session) -> dict:
    """The page's first table: the session, the tracker's settings, speed, recoveries and
    a word on the ESS where it does not vary."""
    from pfmocap.report.plots import ess_varies

    settings = saved.settings
    tracker = settings.get("tracker", {})
    summary = {"session": session.path, "frames": len(saved.arrays["frames"]),
               "strategy": tracker.get("strategy", "?"),
               "particles × layers": f"{tracker.get('n_particles', '?')} × "
                                     f"{tracker.get('n_layers', '?')}",
               "seconds a frame": f"{settings.get('seconds_per_frame', float('nan')):.2f}",
               "recoveries": len(saved.arrays.get("recoveries", []))}
    ess = saved.arrays["ess"]
    if len(ess) and not ess_varies(ess):
        summary["ESS"] = (f"{ess[0]:.0f} in every frame, as the annealing sets it (survival "
                          f"rate × particles): not plotted")
    return summary
