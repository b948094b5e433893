"""OpenSim's inverse kinematics of pfmocap's virtual markers on the scaled model.

    run = opensim_folder(saved, model, fps, out)   # OpenSimRun: files and marker errors

OUT holds ``markers.trc`` (the virtual markers in OpenSim's frame, metres),
``model_scaled.osim``, ``ik.mot`` (the model's coordinates, degrees) and
``ik_marker_errors.sto`` (OpenSim's report: per frame the markers' RMS and largest
error). OpenSim's frame: X forward of the rest pose (pfmocap's −y), Y up (z), Z the
subject's right (−x); the lab's floor and origin are kept.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfmocap.body.markers import virtual_markers
from pfmocap.errors import InputError
from pfmocap.files import atomic_output
from pfmocap.osim.model import (
    add_marker_tasks,
    fit_joint_centres,
    place_markers,
    quiet_stdout,
    require_opensim,
    scaled_model,
)

#: pfmocap's world (z up, facing −y at rest) → OpenSim's (Y up, facing +X): rows X, Y, Z.
TO_OPENSIM = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
#: Markers the IK leaves out: the spine's and clavicles' joints have no point on the model.
LEFT_OUT = {"Pelvis", "Spine", "Thorax", "LClavicle", "RClavicle"}
CLAVICLES = ("l_clavicle", "r_clavicle")


@dataclass
class OpenSimRun:
    """What :func:`opensim_folder` wrote, and OpenSim's marker errors (metres)."""

    out: Path
    files: dict[str, Path] = field(default_factory=dict)
    rms_error: np.ndarray | None = None  # (T,) each frame's markers' RMS
    max_error: np.ndarray | None = None
    scale_factors: dict[str, float] = field(default_factory=dict)
    markers_moved: dict[str, float] = field(default_factory=dict)  # by the placement, m
    joints_moved: dict[str, float] = field(default_factory=dict)  # onto pfmocap's, m


def to_opensim(points: np.ndarray) -> np.ndarray:
    """Points (..., 3) from pfmocap's world into OpenSim's frame."""
    return np.asarray(points) @ TO_OPENSIM.T


def opensim_folder(saved, model, fps: float, out: str | os.PathLike,
                   overwrite: bool = False) -> OpenSimRun:
    """Scale the shipped model to the result's subject and run OpenSim's IK on its virtual
    markers; everything in the folder ``out`` (written whole, then renamed)."""
    from pfmocap.files import check_replaceable
    from pfmocap.io.exports import write_trc

    osim = require_opensim()
    out = Path(out)
    check_replaceable(out, "pfmocap opensim", ("model_scaled.osim",), overwrite)
    if model is None or not hasattr(model, "vertices"):
        raise InputError("the OpenSim steps need a body model with a surface (pca or needle)")
    beta, states = saved.arrays["shape"], saved.arrays["states"]
    subject = {n: to_opensim(p) for n, p in fitting_markers(model, beta, states).items()}
    motion = virtual_markers(model, beta, states)
    scaled = scaled_model(subject)
    used = [n for n in motion.names if n in scaled.marker_names and n not in LEFT_OUT]
    positions = motion.positions[:, [motion.names.index(n) for n in used]]

    partial = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        joints_moved = fit_joint_centres(scaled, subject)
        moved = place_markers(scaled, {n: subject[n] for n in used}, partial)
        _start_near(scaled.model, dict(zip(used, to_opensim(positions[0]), strict=True)))
        trc = partial / "markers.trc"
        write_trc(trc, positions, used, fps, "m", rotation=TO_OPENSIM)
        scaled.save(partial / "model_scaled.osim")
        tool = osim.InverseKinematicsTool()
        tool.setModel(scaled.model)
        tool.setMarkerDataFileName(str(trc))
        tool.setStartTime(0.0)
        tool.setEndTime((len(states) - 1) / fps)
        tool.setResultsDir(str(partial))
        tool.setOutputMotionFileName(str(partial / "ik.mot"))
        tool.set_report_errors(True)
        add_marker_tasks(tool.getIKTaskSet(), used)
        with quiet_stdout():
            ran = tool.run()
        if not ran:
            raise InputError(f"OpenSim's inverse kinematics failed on {saved.path}")
        errors = partial / "_ik_marker_errors.sto"
        errors.rename(partial / "ik_marker_errors.sto")
        table = read_storage(partial / "ik_marker_errors.sto")
        if out.exists():
            shutil.rmtree(out)
        partial.rename(out)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    files = {k: out / f for k, f in (("trc", "markers.trc"), ("osim", "model_scaled.osim"),
                                      ("mot", "ik.mot"), ("errors", "ik_marker_errors.sto"))}
    return OpenSimRun(out=out, files=files, rms_error=table["marker_error_RMS"],
                      max_error=table["marker_error_max"], scale_factors=scaled.factors,
                      markers_moved=moved, joints_moved=joints_moved)


def fitting_markers(model, beta: np.ndarray, states: np.ndarray) -> dict[str, np.ndarray]:
    """The markers the model is fitted to (pfmocap's world): the rest (T-)pose, but the
    shoulders where the clavicles' median over the motion puts them, the arms level from
    there as at rest. The model's shoulders are fixed on its torso, so they go where the
    subject's are while moving (a clavicle 30° from rest moves its shoulder ~7 cm)."""
    skeleton = model.skeleton_for(beta)
    layout = skeleton.layout
    moved = np.zeros((1, layout.size))
    for k, name in enumerate(layout.names):
        if name.split(".")[0] in CLAVICLES:
            moved[0, k] = np.median(states[:, k])
    rest = virtual_markers(model, beta, np.zeros((1, layout.size)))
    clavicles = virtual_markers(model, beta, moved)
    markers = {n: rest.positions[0, k] for k, n in enumerate(rest.names)}
    for side in "LR":
        shift = clavicles[f"{side}Shoulder"][0] - markers[f"{side}Shoulder"]
        for name in (f"{side}Shoulder", f"{side}Elbow", f"{side}Wrist"):
            markers[name] = markers[name] + shift
    return markers


def _start_near(model, first: dict[str, np.ndarray]) -> None:
    """Set the pelvis's default heading and position to the first frame's, so that
    OpenSim's IK starts near the subject wherever they face."""
    if not {"LHip", "RHip"} <= first.keys():
        return
    right = first["RHip"] - first["LHip"]
    forward = np.cross([0.0, 1.0, 0.0], right)
    heading = float(np.arctan2(-forward[2], forward[0]))
    coordinates = model.getCoordinateSet()
    coordinates.get("pelvis_rotation").setDefaultValue(heading)
    state = model.initSystem()
    model.realizePosition(state)
    pelvis = model.getBodySet().get("pelvis").getPositionInGround(state).to_numpy()
    hip = 0.5 * (first["LHip"] + first["RHip"])
    markers = model.getMarkerSet()
    modelled = 0.5 * (markers.get("LHip").getLocationInGround(state).to_numpy()
                      + markers.get("RHip").getLocationInGround(state).to_numpy())
    for axis, value in zip("xyz", pelvis + hip - modelled, strict=True):
        coordinates.get(f"pelvis_t{axis}").setDefaultValue(float(value))
    model.initSystem()


def read_storage(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """An OpenSim .mot/.sto table: its columns by name."""
    lines = Path(path).read_text().splitlines()
    try:
        start = next(k for k, line in enumerate(lines) if line.strip() == "endheader") + 1
    except StopIteration:
        raise InputError(f"{path}: no endheader line; not an OpenSim table") from None
    names = lines[start].split("\t")
    rows = np.array([[float(v) for v in line.split("\t")] for line in lines[start + 1:]
                     if line.strip()])
    return {name.strip(): rows[:, k] for k, name in enumerate(names)}


def inverse_kinematics_mot(saved, model, fps: float, path: str | os.PathLike) -> Path:
    """The IK's .mot alone at ``path`` (the folder's other files discarded)."""
    path = Path(path)
    with tempfile.TemporaryDirectory(dir=path.parent) as work:
        run = opensim_folder(saved, model, fps, Path(work) / "opensim")
        with atomic_output(path) as temporary:
            shutil.copyfile(run.files["mot"], temporary)
    return path


#: The flexions compared with a truth's (degrees).
COMPARED = ("hip_flexion_l", "hip_flexion_r", "knee_angle_l", "knee_angle_r",
            "elbow_flex_l", "elbow_flex_r")


def angles_against(run: OpenSimRun, reference: OpenSimRun) -> dict[str, float]:
    """Each compared coordinate's RMS difference (degrees) from a reference run's (the
    truth's, same frames), and their mean as ``"mean"``."""
    ours, theirs = read_storage(run.files["mot"]), read_storage(reference.files["mot"])
    if len(ours["time"]) != len(theirs["time"]):
        raise InputError(f"{run.out} has {len(ours['time'])} frames, the reference "
                         f"{len(theirs['time'])}")
    rmse = {name: float(np.sqrt(np.mean((ours[name] - theirs[name]) ** 2)))
            for name in COMPARED if name in ours and name in theirs}
    rmse["mean"] = float(np.mean(list(rmse.values())))
    return rmse


def joint_centre_flexions(markers) -> dict[str, np.ndarray]:
    """The knee and elbow flexions worked out from the joint centres (degrees, 180 less the
    angle at the joint), by coordinate name (:data:`pfmocap.osim.model.FLEXIONS`)."""
    from pfmocap.osim.model import FLEXIONS

    angles = {}
    for coordinate, (a, b, c) in FLEXIONS.items():
        u, w = markers[a] - markers[b], markers[c] - markers[b]
        cosine = np.sum(u * w, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(w, axis=1)
        angles[coordinate] = 180.0 - np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))
    return angles
