"""The ``pfmocap`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from pfmocap import __version__
from pfmocap.errors import PfmocapError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``pfmocap`` command and its sub-commands."""
    parser = argparse.ArgumentParser(
        prog="pfmocap",
        description="Markerless human motion capture with particle filters.",
    )
    parser.add_argument("--version", action="version", version=f"pfmocap {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_synth(commands)
    _add_import(commands)
    _add_calibration(commands)
    _add_calibrate(commands)
    _add_masks(commands)
    _add_keypoints(commands)
    _add_init(commands)
    _add_track(commands)
    _add_eval(commands)
    _add_export(commands)
    _add_render(commands)
    _add_report(commands)
    _add_demo(commands)
    return parser


def _add_import(commands) -> None:
    imp = commands.add_parser(
        "import", help="turn a recording (videos or image folders + a calibration) into a "
                       "session",
        description="Make a session folder from a folder of videos or per-camera image "
                    "folders (also Pose2Sim's, FreeMoCap's and EasyMocap's project layouts) "
                    "and a calibration: the cameras matched by name or order, image sizes "
                    "and the world frame (z up, metres) checked; videos are linked, not "
                    "re-encoded.")
    imp.add_argument("recording", help="the recording or project folder")
    imp.add_argument("--calibration", default=None,
                     help="calibration file (default: the one the layout keeps, e.g. "
                          "calibration/*.qca.txt or *.toml)")
    imp.add_argument("--out", required=True, help="the session folder to write")
    imp.add_argument("--frames", default=None, help="frames A:B (A to B − 1, from 0; default "
                                                    "all)")
    imp.add_argument("--fps", type=float, default=None,
                     help="frame rate (default: the videos'; needed for image folders)")
    imp.add_argument("--overwrite", action="store_true", help="replace an existing session")
    imp.add_argument("--masks", default="segmenter", choices=["segmenter", "combined",
                                                              "background", "none"],
                     help="make the foreground masks too, by this method (default "
                          "segmenter; none: later, with `pfmocap masks`)")
    imp.set_defaults(handler=_run_import)


def _run_import(args) -> int:
    import tomllib

    from pfmocap.io.recording import import_recording, parse_frame_range

    path = import_recording(args.recording, args.out, args.calibration,
                            parse_frame_range(args.frames), args.fps, args.overwrite)
    with open(path / "session.toml", "rb") as stream:
        settings = tomllib.load(stream)
    print(f"wrote {path}: {len(settings['cameras'])} cameras "
          f"({', '.join(settings['cameras'])}), {settings['n_frames']} frames at "
          f"{settings['fps']:g} fps, layout {settings['import']['layout']}")
    for note in settings["import"]["notes"]:
        print(f"  {note}")
    if args.masks != "none":
        _make_masks(path, args.masks, overwrite=False)
    return 0


def _add_calibrate(commands) -> None:
    calibrate = commands.add_parser(
        "calibrate", help="calibrate cameras from checkerboard or ChArUco images or videos",
        description="Intrinsics of each camera from board images or a video (OpenCV), then "
                    "the cameras' poses from a board seen by several cameras at once "
                    "(pairwise, then a bundle adjustment), the world on the floor under the "
                    "board of --floor-frame (z up, metres), else in the first camera.")
    calibrate.add_argument("--intrinsics", action="append", required=True, metavar="SOURCE",
                           help="a folder with an image folder or video per camera, or "
                                "NAME=PATH (repeat it for each camera)")
    calibrate.add_argument("--extrinsics", action="append", default=None, metavar="SOURCE",
                           help="synchronised views of a board, as --intrinsics (default: "
                                "the intrinsic sources)")
    calibrate.add_argument("--board", default="checkerboard", choices=["checkerboard",
                                                                         "charuco"])
    calibrate.add_argument("--rows", type=int, required=True,
                           help="inner corners down the board (ChArUco: squares)")
    calibrate.add_argument("--cols", type=int, required=True,
                           help="inner corners across the board (ChArUco: squares)")
    calibrate.add_argument("--square-mm", type=float, required=True, help="square side, mm")
    calibrate.add_argument("--marker-mm", type=float, default=None,
                           help="ChArUco marker side, mm")
    calibrate.add_argument("--dictionary", default="DICT_4X4_50", help="ChArUco dictionary")
    calibrate.add_argument("--floor-frame", type=int, default=None,
                           help="the extrinsic frame whose board lies on the floor")
    calibrate.add_argument("--origin-camera", default=None,
                           help="without a floor frame, the camera the world is fixed to")
    calibrate.add_argument("--distortion", default="standard",
                           choices=["none", "radial", "standard", "full", "rational"])
    calibrate.add_argument("--refine-intrinsics", action="store_true",
                           help="adjust the intrinsics in the bundle adjustment too")
    calibrate.add_argument("--every", type=int, default=1, help="use every n-th frame (1)")
    calibrate.add_argument("--no-extrinsics", action="store_true",
                           help="intrinsics only (the poses left at the origin)")
    calibrate.add_argument("--out", required=True, help="the calibration.toml to write")
    calibrate.add_argument("--quiet", action="store_true", help="no progress bars")
    calibrate.set_defaults(handler=_run_calibrate)


def _camera_sources(values: list[str]) -> dict:
    """NAME=PATH pairs, or folders holding one image folder or video per camera (named by
    their ``camNN`` part where they have one: int_cam01_img → cam01)."""
    import re
    from pathlib import Path

    from pfmocap.errors import InputError
    from pfmocap.io.session import IMAGE_SUFFIXES, VIDEO_SUFFIXES

    sources = {}
    for value in values:
        if "=" in value and not Path(value).exists():
            name, path = value.split("=", 1)
            sources[name] = Path(path)
            continue
        folder = Path(value)
        if not folder.is_dir():
            raise InputError(f"{folder}: no such folder (give a folder of cameras, or "
                             "NAME=PATH)")
        for entry in sorted(folder.iterdir()):
            is_video = entry.is_file() and entry.suffix.lower() in VIDEO_SUFFIXES
            is_images = entry.is_dir() and any(p.suffix.lower() in IMAGE_SUFFIXES
                                               for p in entry.iterdir())
            if is_video or is_images:
                found = re.search(r"cam(?:era)?[_-]?\d+", entry.stem, re.IGNORECASE)
                sources[found.group(0) if found else entry.stem] = entry
        if not sources:
            raise InputError(f"{folder}: no image folders or videos of a board in it")
    return sources


def _run_calibrate(args) -> int:
    from pfmocap.calibrate import CharucoBoard, Checkerboard, calibrate_rig
    from pfmocap.errors import InputError

    if args.board == "charuco":
        if args.marker_mm is None:
            raise InputError("a ChArUco board needs --marker-mm")
        board = CharucoBoard(args.cols, args.rows, args.square_mm / 1000,
                             args.marker_mm / 1000, args.dictionary)
    else:
        board = Checkerboard(args.rows, args.cols, args.square_mm / 1000)
    intrinsic = _camera_sources(args.intrinsics)
    extrinsic = _camera_sources(args.extrinsics) if args.extrinsics else None
    result = calibrate_rig(intrinsic, extrinsic, board, floor_frame=args.floor_frame,
                           origin_camera=args.origin_camera, distortion=args.distortion,
                           refine_intrinsics=args.refine_intrinsics, every=args.every,
                           progress=not args.quiet, extrinsics=not args.no_extrinsics)
    path = result.write(args.out)
    print(f"wrote {path}: {len(result.rig)} cameras")
    print(result.summary())
    return 0


def _add_masks(commands) -> None:
    from pfmocap.masks import MASK_METHODS

    masks = commands.add_parser(
        "masks", help="foreground masks of a session's frames",
        description="Write SESSION/masks/: the learned person segmenter (MediaPipe's "
                    "BlazePose, offline; the default), colour background subtraction "
                    "against a plate estimated from the recording, or both combined; the "
                    "cameras' masks made to agree, bystanders left out.")
    masks.add_argument("session")
    masks.add_argument("--method", default="segmenter", choices=MASK_METHODS,
                       help="segmenter (default), combined or background")
    masks.add_argument("--frames", default=None, help="frames A:B only (default all)")
    masks.add_argument("--overwrite", action="store_true", help="replace existing masks")
    masks.set_defaults(handler=_run_masks)


def _make_masks(path, method: str, overwrite: bool, frames: str | None = None) -> None:
    from pfmocap.io.session import load_session
    from pfmocap.masks import make_masks

    session = load_session(path)
    chosen = None if frames is None else _session_frames(frames, session.n_frames)
    report = make_masks(session, method, overwrite=overwrite, frames=chosen)
    print(f"wrote {session.path / 'masks'}: {report.n_frames} frames × "
          f"{len(report.cameras)} cameras by {method} in {report.seconds:.1f} s "
          f"({report.frames_per_second:.1f} camera frames a second)")
    for name in report.cameras:
        known = report.plate_known.get(name)
        print(f"  {name}: person {report.area[name]:.1%} of the picture"
              + (f", plate {known:.0%} known" if known is not None else "")
              + (f", {report.dropped_parts[name]} parts the other cameras did not back up "
                 "dropped" if report.dropped_parts[name] else "")
              + (f", segmented again {report.resegmented[name]}×"
                 if report.resegmented[name] else "")
              + (f", EMPTY in {report.empty[name]} frames" if report.empty[name] else ""))


def _run_masks(args) -> int:
    _make_masks(args.session, args.method, args.overwrite, args.frames)
    return 0


def _add_keypoints(commands) -> None:
    keypoints = commands.add_parser(
        "keypoints", help="2D body keypoints of a session's frames",
        description="Write SESSION/keypoints.npz: 33 body landmarks a camera and frame by "
                    "MediaPipe's BlazePose, offline (masks by the segmenter write them too). "
                    "init and track use them where a session has them (--no-keypoints: "
                    "silhouettes and edges alone).")
    keypoints.add_argument("session")
    keypoints.add_argument("--frames", default=None, help="frames A:B only (default all)")
    keypoints.add_argument("--overwrite", action="store_true",
                           help="replace an existing keypoints.npz")
    keypoints.add_argument("--quiet", action="store_true", help="no progress bar")
    keypoints.set_defaults(handler=_run_keypoints)


def _run_keypoints(args) -> int:
    import time

    import numpy as np

    from pfmocap.errors import InputError
    from pfmocap.io.session import load_session
    from pfmocap.vision.keypoints import FILE_NAME, JOINT_LANDMARKS, detect_keypoints

    session = load_session(args.session)
    path = session.path / FILE_NAME
    if path.exists() and not args.overwrite:
        raise InputError(f"{path} already exists (pass --overwrite to detect them again)")
    frames = None if args.frames is None else _session_frames(args.frames, session.n_frames)
    started = time.perf_counter()
    found = detect_keypoints(session, frames, progress=not args.quiet)
    seconds = time.perf_counter() - started
    found.write(path)
    seen = found.points[..., list(JOINT_LANDMARKS.values()), 2] >= 0.5  # (F, C, K)
    print(f"wrote {path}: {len(found.frames)} frames × {len(found.cameras)} cameras in "
          f"{seconds:.1f} s")
    for c, name in enumerate(found.cameras):
        nobody = int(np.isnan(found.points[:, c, 0, 0]).sum())
        print(f"  {name}: {seen[:, c].mean():.0%} of the joints' keypoints visible"
              + (f", nobody found in {nobody} frames" if nobody else ""))
    return 0


def _add_calibration(commands) -> None:
    calibration = commands.add_parser("calibration",
                                      help="calibration files: convert, refine",
                                      description="Work with calibration files.")
    actions = calibration.add_subparsers(dest="action", metavar="ACTION", required=True)
    convert = actions.add_parser(
        "convert", help="write any calibration as calibration.toml",
        description="Read a calibration of any supported format (aniposelib/Pose2Sim/"
                    "FreeMoCap TOML, Qualisys .qca.txt, Vicon .xcp, OpenCap .pickle, "
                    "Caliscope, EasyMocap intri.yml/extri.yml, bodytrack .cal) and write it "
                    "as an aniposelib/Pose2Sim calibration.toml in metres.")
    convert.add_argument("source", help="the calibration file or folder")
    convert.add_argument("--out", required=True, help="the calibration.toml to write")
    convert.set_defaults(handler=_run_calibration_convert)
    refine = actions.add_parser(
        "refine", help="refine the cameras' poses from the person's keypoints",
        description="A bundle adjustment of the session's cameras' poses and the 3D points of "
                    "its 2D keypoints (keypoints.npz: pfmocap masks or keypoints write it), "
                    "pulled towards the calibration it starts from (the floor, axes and "
                    "scale kept): a camera a degree or a few centimetres off is brought "
                    "back. Writes SESSION/calibration.toml, the one before kept as "
                    "calibration.unrefined.toml; subjects and results made before it "
                    "belong to the old calibration.")
    refine.add_argument("session")
    refine.add_argument("--out", default=None,
                        help="write the refined calibration.toml here instead")
    refine.set_defaults(handler=_run_calibration_refine)


def _run_calibration_convert(args) -> int:
    from pfmocap.io.calibration import convert_calibration, read_calibration

    path = convert_calibration(args.source, args.out)
    rig = read_calibration(path)
    print(f"wrote {path}: {len(rig)} cameras")
    for camera in rig:
        x, y, z = camera.centre
        print(f"  {camera.name}: {camera.size[0]}×{camera.size[1]} px, f = "
              f"{camera.K[0, 0]:.1f} / {camera.K[1, 1]:.1f} px, centre ({x:.3f}, {y:.3f}, "
              f"{z:.3f}) m")
    return 0


def _run_calibration_refine(args) -> int:
    import shutil
    from pathlib import Path

    from pfmocap.calibrate.person import keypoint_pixels, refine_extrinsics
    from pfmocap.errors import InputError
    from pfmocap.geometry.camera import CameraRig
    from pfmocap.io.calibration import read_calibration_toml, write_calibration_toml
    from pfmocap.io.session import load_session

    session = load_session(args.session)
    if session.keypoints is None:
        raise InputError(f"{session.path}: no keypoints.npz to refine the calibration with "
                         f"(make them with `pfmocap keypoints {session.path}`)")
    calibration = session.path / "calibration.toml"
    if not calibration.is_file():
        raise InputError(f"{session.path}: only a session folder's calibration.toml can be "
                         "refined")
    refined = refine_extrinsics(list(session.cameras), keypoint_pixels(session.keypoints))
    print(refined.summary())
    by_name = {camera.name: camera for camera in refined.cameras}
    whole = read_calibration_toml(calibration)  # cameras the session does not use kept
    rig = CameraRig([by_name.get(camera.name, camera) for camera in whole])
    if args.out is not None:
        out = Path(args.out)
    else:
        out, kept = calibration, session.path / "calibration.unrefined.toml"
        if not kept.exists():
            shutil.copy2(calibration, kept)
            print(f"kept the calibration it started from as {kept}")
    write_calibration_toml(rig, out, {"adjusted": True, "refined_from": "keypoints"})
    print(f"wrote {out}")
    return 0


def _add_demo(commands) -> None:
    demo = commands.add_parser("demo", help="the whole system on shipped data",
                               description="Render a shipped CMU clip into a session, "
                                           "initialise, track, evaluate, export, render and "
                                           "report, in a few minutes; with --real, the same "
                                           "on shipped real footage (Pose2Sim's demo, 4 "
                                           "cameras, 100 frames), from import on.")
    demo.add_argument("--real", action="store_true",
                      help="the shipped real footage instead of a synthetic session")
    demo.add_argument("--frames", type=int, default=None,
                      help="with --real: only the first N frames (default all 100)")
    demo.add_argument("--out", default="demo", help="the folder for everything (demo)")
    demo.add_argument("--seconds", type=float, default=2.5, help="of the clip (2.5)")
    demo.add_argument("--particles", type=int, default=300)
    demo.add_argument("--layers", type=int, default=5)
    demo.add_argument("--starts", type=int, default=None,
                      help="the initialisation's independent searches (default: init's)")
    demo.add_argument("--polish", type=int, default=None, metavar="N",
                      help="the initialisation's last polish, evaluations (default: init's)")
    demo.add_argument("--refine", type=int, default=None, metavar="N",
                      help="evaluations of each tracked frame's last refinement (default: "
                           "track's)")
    demo.add_argument("--overwrite", action="store_true")
    demo.set_defaults(handler=_run_demo)


def _run_demo(args) -> int:
    from pfmocap.demo import run_demo

    if args.real:
        from pfmocap.demo import run_real_demo

        run_real_demo(args.out, frames=args.frames, overwrite=args.overwrite,
                      starts=1 if args.starts is None else args.starts,
                      polish=0 if args.polish is None else args.polish,
                      particles=args.particles, refine=args.refine)
        return 0
    run_demo(args.out, seconds=args.seconds, particles=args.particles, layers=args.layers,
             overwrite=args.overwrite, starts=args.starts, polish=args.polish,
             refine=args.refine)
    return 0


def _add_report(commands) -> None:
    report = commands.add_parser("report", help="a self-contained report.html of a result",
                                 description="The summary, the plots, overlay stills and an "
                                             "interactive 3D view of the motion in one HTML "
                                             "file that needs no network.")
    report.add_argument("result")
    report.add_argument("session")
    report.add_argument("--out", default=None, help="the page (default RESULT/report.html)")
    report.set_defaults(handler=_run_report)


def _run_report(args) -> int:
    import tempfile
    from pathlib import Path

    from pfmocap import checks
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
    from pfmocap.report.plots import ess_varies, plot_mask_iou

    saved = read_result(args.result)
    session = load_session(args.session)
    settings = saved.settings
    tracker = settings.get("tracker", {})
    frames = saved.arrays["frames"]
    summary = {"session": session.path, "frames": len(frames),
               "strategy": tracker.get("strategy", "?"),
               "particles × layers": f"{tracker.get('n_particles', '?')} × "
                                     f"{tracker.get('n_layers', '?')}",
               "seconds a frame": f"{settings.get('seconds_per_frame', float('nan')):.2f}",
               "recoveries": len(saved.arrays.get("recoveries", []))}
    ess = saved.arrays["ess"]
    if len(ess) and not ess_varies(ess):
        summary["ESS"] = (f"{ess[0]:.0f} in every frame, as the annealing sets it (survival "
                          f"rate × particles): not plotted")
    truth_joints = _truth_joints(saved, session.truth)
    if truth_joints is not None:
        errors = motion_errors(saved.joints, truth_joints, saved.joint_names)
        summary.update({"MPJPE (mm)": f"{errors['mpjpe_mm']:.1f}",
                        "PA-MPJPE (mm)": f"{errors['pa_mpjpe_mm']:.1f}",
                        "frames over 100 mm": errors["frames_over_100mm"]})
    left_out = checks.left_out_camera(saved)
    if left_out is not None:
        summary["left out of the tracking"] = left_out
        if left_out not in session.cameras.names:
            left_out = None  # another session's camera: nothing to check it in here
    with tempfile.TemporaryDirectory() as folder:
        pictures = _render_pictures(saved, session, Path(folder), 2, False)
        if session.has_masks:
            agreement = checks.result_agreement(saved, session)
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
                f"{session.path} has no masks/ to check the result against "
                f"(`pfmocap masks` makes them)."])]
        reprojection = checks.keypoint_reprojection(saved, session)
        if reprojection is not None:
            triangulated = checks.keypoint_triangulation(saved, session)
            sections.append(keypoint_section(reprojection, triangulated))
            if triangulated and triangulated["limbs"]["compared"]:
                summary["limbs from the triangulated keypoints, median (mm)"] = (
                    f"{triangulated['limbs']['median_mm']:.1f} as joints, "
                    f"{triangulated['landmarks']['limbs']['median_mm']:.1f} as landmarks")
        from pfmocap.body import load_body_model

        parents = load_body_model(str(saved.arrays["model"])).skeleton.parents
        figure = motion_figure(saved.joints, parents, session.fps, truth_joints)
        out = Path(args.out) if args.out else Path(args.result) / "report.html"
        title = (f"pfmocap: session {session.path.resolve().name}, "
                 f"result {Path(args.result).resolve().name}")
        path = write_report(out, title, summary,
                            [p for p in pictures if p.suffix == ".png"], figure, sections)
    print(f"wrote {path}")
    return 0


def _add_render(commands) -> None:
    render = commands.add_parser("render", help="draw a result over the session's pictures",
                                 description="Overlay stills (and an MP4) of the tracked "
                                             "model on every camera, and plots of the error "
                                             "(with a truth), log-likelihood, ESS and spread.")
    render.add_argument("result")
    render.add_argument("session")
    render.add_argument("--out", required=True, help="folder for the pictures")
    render.add_argument("--stills", type=int, default=4, help="overlay stills (4)")
    render.add_argument("--video", action="store_true", help="also an MP4 of every frame")
    render.set_defaults(handler=_run_render)


def _render_pictures(saved, session, out, stills: int, video: bool) -> list:
    """Overlay stills (and an MP4) and the diagnostics plot of a result, into ``out``."""

    import numpy as np

    from pfmocap.body import load_body_model
    from pfmocap.evaluate import joint_errors_mm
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
    truth_joints = _truth_joints(saved, truth)
    errors = None if truth_joints is None else joint_errors_mm(saved.joints, truth_joints)
    from pfmocap.io.files import atomic_output
    from pfmocap.report.html import motion_figure

    figure = motion_figure(saved.joints, model.skeleton.parents, session.fps, truth_joints)
    with atomic_output(out / "skeleton3d.html") as temporary:  # the 3D skeleton animation
        figure.write_html(str(temporary), include_plotlyjs=True, full_html=True)
    written.append(out / "skeleton3d.html")
    written.append(plot_diagnostics(out / "diagnostics.png", frames,
                                    saved.arrays["log_likelihood"], saved.arrays["ess"],
                                    saved.arrays["spread_mm"],
                                    saved.settings.get("tracker", {}).get("n_particles"),
                                    errors, saved.joint_names))
    return written


def _run_render(args) -> int:
    from pathlib import Path

    from pfmocap.io.results import read_result
    from pfmocap.io.session import load_session

    written = _render_pictures(read_result(args.result), load_session(args.session),
                               Path(args.out), args.stills, args.video)
    for path in written:
        print(f"wrote {path}")
    return 0


def _add_export(commands) -> None:
    from pfmocap.io.exports import FORMATS

    export = commands.add_parser("export", help="write a result for other tools",
                                 description="Export a tracked result as BVH, C3D, OpenSim "
                                             "TRC/MOT, JSON, NPZ or an animated GLB.")
    export.add_argument("result")
    export.add_argument("--format", required=True, choices=FORMATS)
    export.add_argument("--out", default=None, help="file to write (default RESULT/motion.EXT)")
    export.add_argument("--fps", type=float, default=None,
                        help="frame rate, if the result does not record it")
    export.set_defaults(handler=_run_export)


def _run_export(args) -> int:
    from pathlib import Path

    from pfmocap.body import load_body_model
    from pfmocap.errors import InputError
    from pfmocap.io.exports import export
    from pfmocap.io.results import read_result

    saved = read_result(args.result)
    fps = args.fps or saved.settings.get("fps")
    if not fps:
        raise InputError(f"{args.result} records no frame rate: pass --fps")
    model = load_body_model(str(saved.arrays["model"]))
    skeleton = model.skeleton_for(saved.arrays["shape"])
    out = Path(args.out) if args.out else Path(args.result) / f"motion.{args.format}"
    print(f"wrote {export(saved, skeleton, float(fps), args.format, out, model)}")
    return 0


def _truth_joints(saved, truth):
    """The truth's joint positions at the result's frames, or None where the session has
    no truth or names its joints differently."""
    if truth is None or [str(n) for n in truth["joint_names"]] != saved.joint_names:
        return None
    return truth["positions"][saved.arrays["frames"]]


def _add_init(commands) -> None:
    init = commands.add_parser("init", help="estimate the subject's shape and first pose",
                               description="Find the subject's shape and first pose from the "
                                           "session alone and write subject.json.")
    init.add_argument("session", help="a session folder (or a bodytrack sequence folder)")
    init.add_argument("--model", default="pca", choices=["pca", "needle"],
                      help="body model (default pca)")
    init.add_argument("--frames", default="0:1", help="frames A:B to fit the shape on (0:1)")
    init.add_argument("--particles", type=int, default=300, help="particles per search (300)")
    init.add_argument("--layers", type=int, default=8, help="annealing layers (8)")
    init.add_argument("--seed", type=int, default=0)
    init.add_argument("--starts", type=int, default=None,
                      help="independent searches, the best-scoring kept "
                           "(default: pfmocap.tracking.init.STARTS)")
    init.add_argument("--polish", type=int, default=None, metavar="N",
                      help="at the end, search shape and pose together on the whole mesh "
                           "for N evaluations, ~8 ms each (pca model; 0: none; default: "
                           "pfmocap.tracking.init.POLISH)")
    init.add_argument("--no-keypoints", dest="keypoints", action="store_false",
                      help="silhouettes and edges alone, even where the session has 2D "
                           "keypoints")
    init.add_argument("--out", required=True, help="the subject.json to write")
    init.set_defaults(handler=_run_init)


def _session_frames(text: str, n_frames: int) -> range:
    from pfmocap.synth.generate import parse_frames

    return range(n_frames)[parse_frames(text)]


def _initialise(args, session, model, first: int = 0):
    """The subject, for ``init`` on its --frames, for ``track`` on the first tracked frame."""
    from pfmocap.tracking.init import initialise

    frames = (_session_frames(args.frames, session.n_frames) if args.command == "init"
              else range(first, first + 1))
    from pfmocap.tracking.init import POLISH, STARTS

    starts = getattr(args, "starts", None)  # track initialises with the defaults
    polish = getattr(args, "polish", None)
    return initialise(session, model, frames=frames, n_particles=args.particles,
                      n_layers=getattr(args, "init_layers", None) or args.layers,
                      seed=args.seed, progress=True,
                      starts=STARTS if starts is None else starts,
                      polish=POLISH if polish is None else polish, keypoints=args.keypoints)


def _run_init(args) -> int:
    from pfmocap.body import load_body_model
    from pfmocap.io.session import load_session
    from pfmocap.tracking.init import write_subject

    session = load_session(args.session)
    result = _initialise(args, session, load_body_model(args.model))
    path = write_subject(result, args.out)
    m = result.measurements
    print(f"wrote {path}: {result.model} body, height {m['height']:.3f} m, found in "
          f"{result.seconds:.1f} s")
    return 0


def _add_track(commands) -> None:
    from pfmocap.tracking.tracker import STRATEGIES, TRACKING_LEVEL, TrackerSettings

    track = commands.add_parser("track", help="track the subject through a session",
                                description="Track the subject's motion with a particle "
                                            "filter; without --subject, initialise first "
                                            "(on the first tracked frame). A subject "
                                            "initialised on other frames has its pose "
                                            "found at the first tracked frame. Run again, "
                                            "an interrupted track carries on where it "
                                            "stopped, its subject kept.")
    track.add_argument("session")
    track.add_argument("--subject", help="subject.json from pfmocap init")
    track.add_argument("--strategy", default="hierarchical", choices=STRATEGIES)
    defaults = TrackerSettings()
    track.add_argument("--particles", type=int, default=defaults.n_particles,
                       help=f"particles ({defaults.n_particles})")
    track.add_argument("--layers", type=int, default=defaults.n_layers,
                       help=f"annealing layers ({defaults.n_layers})")
    track.add_argument("--self-intersection", action="store_true",
                       help="penalise poses with a limb through the body")
    track.add_argument("--floor", action="store_true",
                       help="penalise poses with a body point below the floor, z = 0")
    track.add_argument("--level", type=int, default=TRACKING_LEVEL,
                       help="pyramid level of the likelihood at the reference scale, "
                            "to which each camera adds its own extra levels (1080×1920 "
                            f"phones: 1) ({TRACKING_LEVEL}; 3 is faster, biased by ~20 mm)")
    track.add_argument("--refine", type=int, default=defaults.refine_evaluations,
                       help=f"likelihood evaluations of each frame's last refinement at "
                            f"pyramid level {defaults.refine_level} "
                            f"({defaults.refine_evaluations}; 0: none, faster)")
    track.add_argument("--frames", default=None, help="frames A:B to track (default all)")
    track.add_argument("--smooth", action="store_true",
                       help="smooth the motion offline at the end (the filtered one is kept)")
    track.add_argument("--leave-out", default=None, metavar="CAM",
                       help="track without camera CAM (and initialise without it, when "
                            "there is no --subject), for `pfmocap eval`'s cross-view check "
                            "in CAM")
    track.add_argument("--no-keypoints", dest="keypoints", action="store_false",
                       help="silhouettes and edges alone, even where the session has 2D "
                            "keypoints")
    track.add_argument("--heading-check", type=int, default=defaults.heading_check,
                       metavar="N",
                       help="every N frames, try the best pose turned front to back, limbs "
                            f"where the other side's were ({defaults.heading_check}; 0: "
                            "never)")
    track.add_argument("--seed", type=int, default=0)
    track.add_argument("--out", required=True, help="the result folder to write")
    track.add_argument("--overwrite", action="store_true")
    track.add_argument("--quiet", action="store_true", help="no progress bar")
    track.set_defaults(handler=_run_track)


CHECKPOINT_EVERY = 10  # frames between the checkpoints of pfmocap track


def _run_track(args) -> int:
    import hashlib
    import json
    import shutil
    import time
    from dataclasses import asdict
    from pathlib import Path

    from pfmocap.body import load_body_model
    from pfmocap.errors import InputError
    from pfmocap.io.results import write_result
    from pfmocap.io.session import load_session
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
    from pfmocap.tracking.init import find_pose, read_subject, write_subject
    from pfmocap.tracking.tracker import TrackState

    if args.level < 0:
        raise InputError(f"--level is a pyramid level (0, 1, 2 …), got {args.level}")
    if args.refine < 0:
        raise InputError(f"--refine is a number of evaluations (0: none), got {args.refine}")
    if args.heading_check < 0:
        raise InputError(f"--heading-check is a number of frames (0: never), got "
                         f"{args.heading_check}")
    session = load_session(args.session)
    if args.leave_out is not None:
        from pfmocap.checks import session_without

        session = session_without(session, args.leave_out)
    frames = _session_frames(args.frames, session.n_frames)
    settings = TrackerSettings(strategy=args.strategy, n_particles=args.particles,
                               n_layers=args.layers, seed=args.seed,
                               self_intersection=args.self_intersection, floor=args.floor,
                               refine_evaluations=args.refine, keypoints=args.keypoints,
                               heading_check=args.heading_check)
    out = Path(args.out)
    if out.exists() and not args.overwrite:
        raise InputError(f"{out} already exists (choose another --out, or --overwrite)")
    # the work in progress beside the result: the subject and its start, and checkpoints,
    # so that an interrupted run carries on when run again, initialisation included
    partial = out.with_name(out.name + ".partial")
    checkpoint, inputs_file = partial / "checkpoint.npz", partial / "run.json"
    kept_subject = partial / "subject.json"
    subject_source = (hashlib.sha256(Path(args.subject).read_bytes()).hexdigest()
                      if args.subject and Path(args.subject).is_file() else args.subject)
    inputs = json.dumps({"session": str(Path(args.session).resolve()),
                         "frames": [frames.start, frames.stop],
                         "settings": asdict(settings), "level": args.level,
                         "subject": subject_source, "leave_out": args.leave_out},
                        sort_keys=True)
    carried_on = (inputs_file.is_file() and inputs_file.read_text() == inputs
                  and kept_subject.is_file())
    if carried_on:
        subject = read_subject(kept_subject)
        model = load_body_model(subject.model)
        start = subject.frame_states[frames[0]]
    else:
        if args.subject:
            subject = read_subject(args.subject)
            model = load_body_model(subject.model)
        else:
            model = load_body_model("pca")
            subject = _initialise(args, session, model, frames[0])
        start = subject.frame_states.get(frames[0])
        if start is None:
            known = ", ".join(str(t) for t in sorted(subject.frame_states)) or "unknown"
            print(f"the subject was initialised on frame {known}, not {frames[0]}: finding "
                  f"its pose at frame {frames[0]} (shape kept)", flush=True)
            start = find_pose(session, model, subject.shape, frames[0], seed=args.seed,
                              keypoints=args.keypoints)
            subject.frame_states[frames[0]] = start
        if partial.exists():
            shutil.rmtree(partial)
        partial.mkdir(parents=True)
        write_subject(subject, kept_subject)
        inputs_file.write_text(inputs)
    likelihood = tracking_likelihood(model, subject.shape, session.cameras, args.level)
    tracker = Tracker(model, subject.shape, likelihood, settings)
    resume = None
    if carried_on and checkpoint.is_file():
        resume = TrackState.load(checkpoint)
        print(f"resuming after frame {resume.done} of {len(frames)} ({checkpoint})")

    def save(state):
        if state.done % CHECKPOINT_EVERY == 0 and state.done < len(frames):
            state.save(checkpoint)

    started = time.perf_counter()
    result = tracker.track(session, start, frames, progress=not args.quiet, resume=resume,
                           on_frame=save)
    seconds = time.perf_counter() - started
    if args.smooth:
        from pfmocap.tracking.smoothing import smooth_result

        result = smooth_result(result, tracker.skeleton, session.fps)
    path = write_result(args.out, result, subject.shape, model.skeleton.joint_names,
                        model.name, {"tracker": result.settings,
                                     "likelihood": {"kind": likelihood.kind,
                                                    "level": args.level,
                                                    "keypoints": bool(
                                                        args.keypoints
                                                        and session.keypoints is not None)},
                                     "session": str(Path(args.session).resolve()),
                                     "cameras": session.cameras.names,
                                     "left_out_camera": args.leave_out,
                                     "subject": subject.to_json(),
                                     "seconds": seconds, "fps": session.fps,
                                     "seconds_per_frame": seconds / len(frames)},
                        overwrite=args.overwrite)
    print(f"wrote {path}: {len(frames)} frames in {seconds:.1f} s "
          f"({seconds / len(frames):.2f} s a frame), {len(result.recoveries)} recoveries")
    return 0


def _add_eval(commands) -> None:
    evaluate = commands.add_parser(
        "eval", help="check a result against the session's masks (and its truth, if any)",
        description="Without truth: the tracked body's silhouette against each camera's "
                    "mask (IoU per camera and frame: mean, median, min, frames under 0.5); "
                    "for a result tracked with --leave-out CAM, the IoU in CAM, which the "
                    "tracker never saw, as the cross-view figure. With keypoints.npz, the "
                    "tracked joints against the 2D keypoints (px) and against the joints "
                    "triangulated from three or more cameras' keypoints (mm). With truth.npz also "
                    "MPJPE, PA-MPJPE, frames over 100 mm and per-joint errors.")
    evaluate.add_argument("result")
    evaluate.add_argument("session")
    evaluate.add_argument("--json", action="store_true", help="print one JSON object")
    evaluate.add_argument("--cross-view", action="store_true",
                          help="also track the result's frames once per camera, without "
                               "it, and measure the IoU in it: as many tracks as cameras, "
                               "each as long as the result's own (see its settings.json)")
    evaluate.set_defaults(handler=_run_eval)


def _run_eval(args) -> int:
    import json

    from pfmocap import checks
    from pfmocap.errors import InputError
    from pfmocap.evaluate import motion_errors
    from pfmocap.io.results import read_result
    from pfmocap.io.session import load_session

    result = read_result(args.result)
    session = load_session(args.session)
    truth = session.truth
    if truth is None and not session.has_masks:
        raise InputError(f"{args.session}: the session has neither truth.npz nor masks/ to "
                         f"check the result against (make masks with `pfmocap masks "
                         f"{args.session}`)")
    frames = result.arrays["frames"]
    report: dict = {"frames": int(len(frames))}
    lines: list[str] = []
    if truth is not None:
        if frames.max() >= len(truth["positions"]):
            raise InputError(f"{args.result} has frames beyond the truth of {args.session}")
        names = [str(n) for n in truth["joint_names"]]
        if names != result.joint_names:
            raise InputError("the result and the truth name their joints differently")
        errors = motion_errors(result.joints, truth["positions"][frames], names)
        report.update({k: v for k, v in errors.items() if k != "per_frame_mm"})
        lines.append(f"{errors['frames']} frames: MPJPE {errors['mpjpe_mm']:.1f} mm, "
                     f"PA-MPJPE {errors['pa_mpjpe_mm']:.1f} mm, "
                     f"{errors['frames_over_100mm']} frames over 100 mm")
        lines += [f"  {joint:12s} {value:6.1f} mm"
                  for joint, value in errors["per_joint_mm"].items()]
    left_out = checks.left_out_camera(result)
    if args.cross_view and left_out is not None:
        raise InputError(f"{args.result} was tracked without {left_out}: its IoU there is "
                         f"already the cross-view figure (--cross-view is for results "
                         f"tracked with every camera)")
    if left_out is not None and left_out not in session.cameras.names:
        raise InputError(f"{args.result} was tracked without camera {left_out!r}, which "
                         f"{args.session} does not have ({session.cameras.names})")
    if session.has_masks:
        agreement = checks.result_agreement(result, session)
        cross_view = (checks.cross_view(result, session, progress=not args.json)
                      if args.cross_view else None)
        report["mask_iou"] = checks.iou_figures(agreement, left_out, cross_view)
        lines += checks.iou_table(report["mask_iou"])
    else:
        report["mask_iou"] = None
        lines.append(f"mask IoU: {args.session} has no masks/ (`pfmocap masks` makes them)")
    report["keypoints"] = checks.keypoint_reprojection(result, session)
    if report["keypoints"] is None:
        lines.append(f"keypoint reprojection: {args.session} has no 2D keypoints "
                     "(`pfmocap keypoints` detects them)")
    else:
        lines += checks.keypoint_table(report["keypoints"])
    report["triangulated"] = checks.keypoint_triangulation(result, session)
    if report["triangulated"] is not None:
        lines += checks.triangulation_table(report["triangulated"])
    if args.json:
        print(json.dumps(report))
    else:
        print("\n".join(lines))
    return 0


def _add_synth(commands) -> None:
    from pfmocap.geometry.rigs import RIG_LAYOUTS
    from pfmocap.synth.noise import PRESETS

    synth = commands.add_parser(
        "synth", help="render a BVH clip on a body through a camera rig into a session",
        description="Render real motion capture (a BVH clip) on the data-driven body through "
                    "a camera rig into a session folder with exact ground truth (truth.npz).")
    synth.add_argument("clip", help="the BVH file (CMU, Bandai Namco, …)")
    synth.add_argument("--out", required=True, help="the session folder to write")
    synth.add_argument("--rig", default="humaneva4", choices=sorted(RIG_LAYOUTS),
                       help="camera layout (default humaneva4: four 656×490 colour cameras "
                            "in the corners, 2 m high)")
    synth.add_argument("--rig-radius", type=float, default=None,
                       help="cameras' distance from the centre of the motion, metres "
                            "(default: the rig's, widened for large motions)")
    synth.add_argument("--frames", default=None,
                       help="clip frames A:B to use (A to B-1, from 0, at the clip's rate; "
                            "default all)")
    synth.add_argument("--fps", type=float, default=60.0, help="session frame rate (60)")
    synth.add_argument("--noise", default="realistic", choices=list(PRESETS),
                       help="clean, realistic (the default) or hard; see the README")
    synth.add_argument("--height", type=float, default=None,
                       help="the subject's height in metres (default: the shape's own)")
    synth.add_argument("--shape-seed", type=int, default=0, help="which subject shape (0)")
    synth.add_argument("--seed", type=int, default=0, help="seed of everything else (0)")
    synth.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    synth.add_argument("--quiet", action="store_true", help="no progress bar")
    synth.set_defaults(handler=_run_synth)


def _run_synth(args) -> int:
    from pfmocap.synth.generate import parse_frames, synthesise

    path = synthesise(args.clip, args.out, rig=args.rig, frames=parse_frames(args.frames),
                      fps=args.fps, noise=args.noise, height=args.height,
                      shape_seed=args.shape_seed, seed=args.seed, rig_radius=args.rig_radius,
                      overwrite=args.overwrite, progress=not args.quiet)
    print(f"wrote {path}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; user errors print a one-line message and return 1."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command is None:
            parser.print_help()
            return 0
        handler = getattr(args, "handler", None)
        if handler is None:  # pragma: no cover - every sub-command sets one
            parser.error(f"unknown command {args.command!r}")
        return int(handler(args) or 0)
    except PfmocapError as error:
        print(f"pfmocap: error: {error}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
