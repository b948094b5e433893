"""The ``pfmocap`` command."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from pfmocap import __version__
from pfmocap.errors import PfmocapError


def whole(least: int, most: int | None = None):
    """An argument type: a whole number from ``least`` (to ``most``)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < least or (most is not None and value > most):
            span = f"from {least} to {most}" if most is not None else f"{least} or more"
            raise argparse.ArgumentTypeError(f"must be {span}, got {value}")
        return value

    return parse


def positive_number(text: str) -> float:
    """An argument type: a finite number above 0."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number above 0, got {text}")
    return value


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
    _add_opensim(commands)
    _add_render(commands)
    _add_report(commands)
    _add_demo(commands)
    _add_batch(commands)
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
    imp.add_argument("--fps", type=positive_number, default=None,
                     help="frame rate (default: the videos'; needed for image folders)")
    imp.add_argument("--overwrite", action="store_true", help="replace an existing session")
    imp.add_argument("--masks", default="segmenter", choices=["segmenter", "combined",
                                                              "background", "none"],
                     help="make the foreground masks too, by this method (default "
                          "segmenter; none: later, with `pfmocap masks`)")
    imp.set_defaults(handler=_run_import)


def _run_import(args) -> int:
    import tomllib

    from pfmocap import pipeline
    from pfmocap.io.recording import parse_frame_range

    path = pipeline.import_recording(args.recording, args.out, args.calibration,
                                     parse_frame_range(args.frames), args.fps, args.overwrite,
                                     masks=None)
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
    calibrate.add_argument("--rows", type=whole(2), required=True,
                           help="inner corners down the board (ChArUco: squares)")
    calibrate.add_argument("--cols", type=whole(2), required=True,
                           help="inner corners across the board (ChArUco: squares)")
    calibrate.add_argument("--square-mm", type=positive_number, required=True,
                           help="square side, mm")
    calibrate.add_argument("--marker-mm", type=positive_number, default=None,
                           help="ChArUco marker side, mm")
    calibrate.add_argument("--dictionary", default="DICT_4X4_50", help="ChArUco dictionary")
    calibrate.add_argument("--floor-frame", type=whole(0), default=None,
                           help="the extrinsic frame whose board lies on the floor")
    calibrate.add_argument("--origin-camera", default=None,
                           help="without a floor frame, the camera the world is fixed to")
    calibrate.add_argument("--distortion", default="standard",
                           choices=["none", "radial", "standard", "full", "rational"])
    calibrate.add_argument("--refine-intrinsics", action="store_true",
                           help="adjust the intrinsics in the bundle adjustment too")
    calibrate.add_argument("--every", type=whole(1), default=1, help="use every n-th frame (1)")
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
    from pfmocap import pipeline
    from pfmocap.io.session import frame_ranges, load_session

    session = load_session(path)
    chosen = None if frames is None else _session_frames(frames, session.n_frames)
    report = pipeline.make_masks(session, method, overwrite=overwrite, frames=chosen)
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
              + (f", EMPTY in {report.empty[name]} frames" if report.empty[name] else "")
              + (f", no picture of frames {frame_ranges(report.dropped[name])}"
                 if report.dropped.get(name) else ""))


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
    from pfmocap import pipeline

    refined, out, kept = pipeline.refine_calibration(args.session, args.out)
    print(refined.summary())
    if kept is not None:
        print(f"kept the calibration it started from as {kept}")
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
    demo.add_argument("--frames", type=whole(1), default=None,
                      help="with --real: only the first N frames (default all 100)")
    demo.add_argument("--out", default="demo", help="the folder for everything (demo)")
    demo.add_argument("--seconds", type=positive_number, default=2.5, help="of the clip (2.5)")
    demo.add_argument("--particles", type=whole(2), default=None,
                      help="of the tracker (default: track's)")
    demo.add_argument("--layers", type=whole(1), default=5)
    demo.add_argument("--starts", type=whole(1), default=None,
                      help="the initialisation's independent searches (default: init's)")
    demo.add_argument("--polish", type=whole(0), default=None, metavar="N",
                      help="the initialisation's last polish, evaluations (default: init's)")
    demo.add_argument("--refine", type=whole(0), default=None, metavar="N",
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
    from pfmocap import pipeline

    print(f"wrote {pipeline.report(args.result, args.session, args.out)}")
    return 0


def _add_render(commands) -> None:
    render = commands.add_parser("render", help="draw a result over the session's pictures",
                                 description="Overlay stills (and an MP4) of the tracked "
                                             "model on every camera, and plots of the error "
                                             "(with a truth), log-likelihood, ESS and spread.")
    render.add_argument("result")
    render.add_argument("session")
    render.add_argument("--out", required=True, help="folder for the pictures")
    render.add_argument("--stills", type=whole(0), default=4, help="overlay stills (4)")
    render.add_argument("--video", action="store_true", help="also an MP4 of every frame")
    render.set_defaults(handler=_run_render)


def _run_render(args) -> int:
    from pfmocap import pipeline

    for path in pipeline.render(args.result, args.session, args.out, args.stills, args.video):
        print(f"wrote {path}")
    return 0


def _add_export(commands) -> None:
    from pfmocap.io.exports import TRC_UNITS
    from pfmocap.pipeline import EXPORT_FORMATS

    export = commands.add_parser("export", help="write a result for other tools",
                                 description="Export a tracked result as BVH, C3D, TRC "
                                             "(virtual markers, Pose2Sim's names), an "
                                             "OpenSim IK MOT (needs opensim), JSON, NPZ, "
                                             "an animated GLB or a Blender scene (needs "
                                             "Blender's Python).")
    export.add_argument("result")
    export.add_argument("--format", required=True, choices=EXPORT_FORMATS)
    export.add_argument("--out", default=None, help="file to write (default RESULT/motion.EXT)")
    export.add_argument("--fps", type=positive_number, default=None,
                        help="frame rate, if the result does not record it")
    export.add_argument("--units", choices=tuple(TRC_UNITS), default="m",
                        help="the TRC's units (default m, as OpenSim expects)")
    export.add_argument("--session", default=None,
                        help="for --format blend: the session, whose cameras and pictures "
                             "go into the scene")
    export.set_defaults(handler=_run_export)


def _run_export(args) -> int:
    from pfmocap import pipeline

    path = pipeline.export(args.result, args.format, args.out, args.fps, args.units,
                           args.session)
    print(f"wrote {path}")
    return 0


def _add_opensim(commands) -> None:
    osim = commands.add_parser(
        "opensim", help="scale an OpenSim model to the subject and run its inverse "
                        "kinematics",
        description="Scale the shipped OpenSim full-body model (Pose2Sim's, from Rajagopal "
                    "et al. 2016) to the tracked subject and run OpenSim's inverse "
                    "kinematics on pfmocap's virtual markers: OUT/model_scaled.osim, "
                    "OUT/ik.mot (the model's coordinates, degrees), OUT/markers.trc, "
                    "OUT/ik_marker_errors.sto. Needs the opensim package "
                    "(pip install 'pfmocap[opensim]').")
    osim.add_argument("result")
    osim.add_argument("--out", required=True, help="folder to write")
    osim.add_argument("--session", default=None,
                      help="the session tracked: where it has its truth, the truth's motion "
                           "is run too and the flexions compared")
    osim.add_argument("--overwrite", action="store_true",
                      help="replace OUT if it is an OpenSim folder pfmocap wrote")
    osim.set_defaults(handler=_run_opensim)


def _run_opensim(args) -> int:
    import json

    from pfmocap import pipeline

    summary = pipeline.opensim(args.result, args.out, args.session, args.overwrite)
    print(f"OpenSim IK of {summary['frames']} frames: marker RMS "
          f"{summary['marker_rms_mm_median']} mm (median; worst frame "
          f"{summary['marker_rms_mm_max']} mm)")
    if "against_truth_deg" in summary:
        print("against the truth (RMS, degrees): " + ", ".join(
            f"{k} {v}" for k, v in summary["against_truth_deg"].items()))
    print(json.dumps(summary, indent=2))
    return 0


def _add_init(commands) -> None:
    init = commands.add_parser("init", help="estimate the subject's shape and first pose",
                               description="Find the subject's shape and first pose from the "
                                           "session alone and write subject.json.")
    init.add_argument("session", help="a session folder (or a bodytrack sequence folder)")
    init.add_argument("--model", default="pca", choices=["pca", "needle"],
                      help="body model (default pca)")
    init.add_argument("--frames", default="0:1", help="frames A:B to fit the shape on (0:1)")
    init.add_argument("--particles", type=whole(1), default=300, help="particles per search (300)")
    init.add_argument("--layers", type=whole(1), default=8, help="annealing layers (8)")
    init.add_argument("--seed", type=whole(0), default=0)
    init.add_argument("--starts", type=whole(1), default=None,
                      help="independent searches, the best-scoring kept; the two whose "
                           "first poses score best go on to the height and shape "
                           "(default: pfmocap.tracking.init.STARTS)")
    init.add_argument("--polish", type=whole(0), default=None, metavar="N",
                      help="at the end, search shape and pose together on the whole mesh "
                           "for N evaluations, ~2 ms each (pca model; 0: none; default: "
                           "pfmocap.tracking.init.POLISH)")
    init.add_argument("--no-keypoints", dest="keypoints", action="store_false",
                      help="silhouettes and edges alone, even where the session has 2D "
                           "keypoints")
    init.add_argument("--out", required=True, help="the subject.json to write")
    init.set_defaults(handler=_run_init)


def _session_frames(text: str, n_frames: int) -> range:
    """The frames ``A:B`` of a session of ``n_frames``: all of them in it, at least one."""
    from pfmocap.errors import InputError
    from pfmocap.synth.generate import parse_frames

    chosen = parse_frames(text)
    frames = range(n_frames)[chosen]
    beyond = any(v is not None and v > n_frames for v in (chosen.start, chosen.stop))
    if not frames or beyond:
        raise InputError(f"--frames {text}: the session has {n_frames} frames (0:{n_frames})")
    return frames


def _run_init(args) -> int:
    from pfmocap import pipeline
    from pfmocap.io.session import load_session
    from pfmocap.io.subject import write_subject

    session = load_session(args.session)
    options = pipeline.InitOptions(args.particles, args.layers, args.seed, args.starts,
                                   args.polish, args.keypoints)
    result = pipeline.initialise(session, args.model,
                                 _session_frames(args.frames, session.n_frames), options)
    path = write_subject(result, args.out)
    m = result.measurements
    print(f"wrote {path}: {result.model} body, height {m['height']:.3f} m, found in "
          f"{result.seconds:.1f} s")
    return 0


def _add_track(commands) -> None:
    from pfmocap.likelihood.protocol import MAX_LEVEL, TRACKING_LEVEL
    from pfmocap.tracking.tracker import STRATEGIES, TrackerSettings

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
    track.add_argument("--particles", type=whole(2), default=defaults.n_particles,
                       help=f"particles ({defaults.n_particles})")
    track.add_argument("--layers", type=whole(1), default=defaults.n_layers,
                       help=f"annealing layers ({defaults.n_layers})")
    track.add_argument("--coupling-layers", type=whole(0), default=defaults.coupling_layers,
                       metavar="N",
                       help="hierarchical: N layers more over the root, spine and hips "
                            f"together ({defaults.coupling_layers})")
    track.add_argument("--self-intersection", action="store_true",
                       help="penalise poses with a limb through the body")
    track.add_argument("--floor", action="store_true",
                       help="penalise poses with a body point below the floor, z = 0")
    track.add_argument("--level", type=whole(0, MAX_LEVEL), default=TRACKING_LEVEL,
                       help="pyramid level of the likelihood at the reference scale, "
                            "to which each camera adds its own extra levels (1080×1920 "
                            f"phones: 1) ({TRACKING_LEVEL}; 3 is faster, biased by ~20 mm)")
    track.add_argument("--refine", type=whole(0), default=defaults.refine_evaluations,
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
    track.add_argument("--heading-check", type=whole(0), default=defaults.heading_check,
                       metavar="N",
                       help="every N frames, try the best pose turned front to back, limbs "
                            f"where the other side's were ({defaults.heading_check}; 0: "
                            "never)")
    track.add_argument("--seed", type=whole(0), default=0)
    track.add_argument("--out", required=True, help="the result folder to write")
    track.add_argument("--overwrite", action="store_true")
    track.add_argument("--quiet", action="store_true", help="no progress bar")
    track.set_defaults(handler=_run_track)


def _run_track(args) -> int:
    from pfmocap import pipeline
    from pfmocap.io.session import load_session
    from pfmocap.tracking import TrackerSettings

    settings = TrackerSettings(strategy=args.strategy, n_particles=args.particles,
                               n_layers=args.layers, coupling_layers=args.coupling_layers,
                               seed=args.seed, self_intersection=args.self_intersection,
                               floor=args.floor,
                               refine_evaluations=args.refine, keypoints=args.keypoints,
                               heading_check=args.heading_check)
    pipeline.check_track_settings(settings, args.level)
    frames = None if args.frames is None else _session_frames(
        args.frames, load_session(args.session).n_frames)  # None: the pipeline's, all
    run = pipeline.track(args.session, args.out, args.subject, settings, args.level, frames,
                         args.leave_out, args.smooth, args.overwrite, not args.quiet)
    print(f"wrote {run.path}: {run.frames} frames in {run.seconds:.1f} s "
          f"({run.seconds / run.frames:.2f} s a frame), {len(run.recoveries)} recoveries")
    tracked = run.frames - (run.resumed_after or 0)
    steps = [(step, seconds / tracked) for step, seconds in run.seconds_by_step.items()
             if tracked and seconds >= 0.01 * run.seconds]
    if steps:
        print("  a frame's time: " + ", ".join(f"{step} {seconds:.2f} s"
                                             for step, seconds in steps))
    for note in run.notes:
        print(f"  warning: {note}")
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

    from pfmocap import pipeline

    evaluation = pipeline.evaluate(args.result, args.session, args.cross_view,
                                   progress=not args.json)
    print(json.dumps(evaluation.figures) if args.json else "\n".join(evaluation.lines))
    return 0


def _add_batch(commands) -> None:
    batch = commands.add_parser(
        "batch", help="every take under a folder, import to report, on Dask",
        description="Find every session folder and recording (videos or image folders with a "
                    "calibration) under ROOT and run import → masks → init → track → eval → "
                    "export → report for each, as Dask tasks (a LocalCluster, or the scheduler "
                    "at --scheduler) or, with --workers 0, one after another here. A take "
                    "whose outputs are whole is skipped, an interrupted one resumes; a failed "
                    "take is reported in OUT/batch.csv and OUT/batch.html and the others go "
                    "on. Options come from batch.toml files (ROOT's, or --config; those in "
                    "the folders down to each take; their [folders.\"PATH\"] tables).")
    batch.add_argument("root", help="the folder of takes")
    batch.add_argument("--out", required=True, help="the batch's output folder")
    batch.add_argument("--config", default=None, help="the batch.toml (default ROOT/batch.toml)")
    batch.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="a running Dask scheduler (tcp://host:8786); default a LocalCluster")
    batch.add_argument("--workers", type=whole(0), default=None, metavar="N",
                       help="LocalCluster worker processes (default cores ÷ threads; 0: no "
                            "Dask, the takes one after another in this process)")
    batch.add_argument("--threads-per-worker", type=whole(1), default=1, metavar="T",
                       help="numba threads of each worker (1)")
    batch.add_argument("--oversubscribe", action="store_true",
                       help="allow workers × threads above the cores")
    batch.add_argument("--quiet", action="store_true", help="no progress bar")
    batch.set_defaults(handler=_run_batch)


def _run_batch(args) -> int:
    from pfmocap.batch import run_batch

    run = run_batch(args.root, args.out, args.config, args.scheduler, args.workers,
                    args.threads_per_worker, args.oversubscribe, not args.quiet)
    for row in run.rows:
        figure = f", MPJPE {row['mpjpe_mm']:.1f} mm" if row.get("mpjpe_mm") is not None else ""
        print(f"  {row['take']}: {row['status']}{figure}"
              + (f" — {row['error']}" if row["status"] == "failed" else ""))
    print(f"wrote {run.out / 'batch.csv'} and batch.html: {len(run.rows)} takes, "
          f"{len(run.failed)} failed, in {run.seconds:.1f} s")
    return 1 if run.failed else 0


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
    synth.add_argument("--rig-radius", type=positive_number, default=None,
                       help="cameras' distance from the centre of the motion, metres "
                            "(default: the rig's, widened for large motions)")
    synth.add_argument("--frames", default=None,
                       help="clip frames A:B to use (A to B-1, from 0, at the clip's rate; "
                            "default all)")
    synth.add_argument("--fps", type=positive_number, default=60.0, help="session frame rate (60)")
    synth.add_argument("--noise", default="realistic", choices=list(PRESETS),
                       help="clean, realistic (the default) or hard; see the README")
    synth.add_argument("--height", type=positive_number, default=None,
                       help="the subject's height in metres (default: the shape's own)")
    synth.add_argument("--shape-seed", type=whole(0), default=0, help="which subject shape (0)")
    synth.add_argument("--seed", type=whole(0), default=0, help="seed of everything else (0)")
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
    except BrokenPipeError:  # the reader stopped listening (`pfmocap eval … | head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
