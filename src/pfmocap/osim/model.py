"""The shipped OpenSim model, pfmocap's virtual markers on it, and its fitting to a subject.

The model is Pose2Sim's ``Model_Pose2Sim_simple.osim`` (a full body adapted from
Rajagopal et al. 2016, no muscles; BSD-3, see ``data/README.md``). Its markers are
pfmocap's (:mod:`pfmocap.body.markers`): the joint-centre markers sit at the model's
joints (the hip, knee, ankle, toe, shoulder, elbow and wrist joints' locations in their
parent bodies, and the head–torso joint for pfmocap's skull base; pfmocap's neck joint,
at the shoulders' height, is the ``Neck`` marker on the torso), the surface markers
(crown, nose, heels, toes) where Pose2Sim's HALPE_26 marker set puts them.

Fitting takes the subject at rest (pfmocap knows its shape exactly): :func:`scaled_model`
scales the bodies by the ratio of the subject's marker distances to the model's,
:func:`fit_joint_centres` then moves the joints onto the subject's, and
:func:`place_markers` the surface markers onto its surface (OpenSim's MarkerPlacer).
"""

from __future__ import annotations

import os
import re
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError

MODEL_FILE = "Model_Pose2Sim_simple.osim"
SURFACE_MARKER_FILE = "Markers_Halpe26.xml"

#: A joint-centre marker: (body it is fixed to, the joint whose location in that body
#: it is). "Hip" is the hips' midpoint.
JOINT_CENTRES = {
    "LHip": ("pelvis", "hip_l"), "RHip": ("pelvis", "hip_r"),
    "LKnee": ("femur_l", "walker_knee_l"), "RKnee": ("femur_r", "walker_knee_r"),
    "LAnkle": ("tibia_l", "ankle_l"), "RAnkle": ("tibia_r", "ankle_r"),
    "LToe": ("calcn_l", "mtp_l"), "RToe": ("calcn_r", "mtp_r"),
    "LShoulder": ("torso", "acromial_l"), "RShoulder": ("torso", "acromial_r"),
    "LElbow": ("humerus_l", "elbow_l"), "RElbow": ("humerus_r", "elbow_r"),
    "LWrist": ("radius_l", "radius_hand_l"), "RWrist": ("radius_r", "radius_hand_r"),
    "SkullBase": ("torso", "head_torso"),
}
SURFACE = ("Head", "Nose", "LHeel", "LBigToe", "LSmallToe", "RHeel", "RBigToe", "RSmallToe")

#: Scale measurements: marker pairs (averaged) → the bodies they scale, on which axes
#: (the body's X forward, Y up, Z right). "MidShoulder" is the shoulders' midpoint.
MEASUREMENTS = {
    "hip width": ([("LHip", "RHip")], ["pelvis", "sacrum"], "z"),
    "shoulder width": ([("LShoulder", "RShoulder")], ["torso"], "z"),
    "torso": ([("Hip", "MidShoulder")], ["torso"], "xy"),
    "thigh": ([("LHip", "LKnee"), ("RHip", "RKnee")], ["femur_l", "femur_r"], "xyz"),
    "shank": ([("LKnee", "LAnkle"), ("RKnee", "RAnkle")], ["tibia_l", "tibia_r"], "xyz"),
    "foot": ([("LHeel", "LBigToe"), ("RHeel", "RBigToe")],
             ["talus_l", "calcn_l", "toes_l", "talus_r", "calcn_r", "toes_r"], "xyz"),
    "arm": ([("LShoulder", "LElbow"), ("RShoulder", "RElbow")], ["humerus_l", "humerus_r"],
            "xyz"),
    "forearm": ([("LElbow", "LWrist"), ("RElbow", "RWrist")],
                ["ulna_l", "radius_l", "hand_l", "ulna_r", "radius_r", "hand_r"], "xyz"),
    "head": ([("Head", "Nose")], ["head"], "xyz"),
}
#: Markers that marker placement may move on their bodies (the joint centres stay at the
#: model's joints, which they turn about).
PLACED = ("Neck", "Head", "Nose", "LHeel", "LBigToe", "LSmallToe", "RHeel", "RBigToe",
          "RSmallToe")
SCALING_PASSES = 3  # the chains' factors interact (hip–shoulder spans pelvis and torso)
#: IK weights, 1 for the others (after Pose2Sim's: hips 2, the head's points 0.1; the
#: neck, whose two joints in pfmocap are one in the model, 0.2).
IK_WEIGHTS = {"LHip": 2.0, "RHip": 2.0, "Head": 0.1, "Nose": 0.1, "Neck": 0.2}
#: The flexions compared with the truth: coordinate → the three markers whose angle it is.
FLEXIONS = {"knee_angle_l": ("LHip", "LKnee", "LAnkle"),
            "knee_angle_r": ("RHip", "RKnee", "RAnkle"),
            "elbow_flex_l": ("LShoulder", "LElbow", "LWrist"),
            "elbow_flex_r": ("RShoulder", "RElbow", "RWrist")}


def require_opensim():
    """The ``opensim`` module, or an error saying how to install it."""
    try:
        import opensim
    except ImportError:
        raise InputError("the OpenSim steps need the opensim package: pip install "
                         "'pfmocap[opensim]' (or pip install opensim)") from None
    opensim.Logger.setLevelString("error")
    opensim.Logger.removeFileSink()  # else OpenSim writes opensim.log wherever it runs
    return opensim


@contextmanager
def quiet_stdout():
    """OpenSim's tools print the model's summary to the C++ standard output: sent to
    /dev/null while they run (the file descriptor itself, which Python's redirection
    does not reach)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def data_file(name: str) -> Path:
    return Path(str(resources.files("pfmocap.osim") / "data" / name))


@dataclass
class ScaledModel:
    """An OpenSim model with pfmocap's markers, scaled to a subject; ``factors`` by
    measurement."""

    model: object
    factors: dict[str, float]
    marker_names: list[str]

    def save(self, path: str | os.PathLike) -> Path:
        from pfmocap.files import atomic_output

        path = Path(path)
        with atomic_output(path) as temporary:
            self.model.printToXML(str(temporary))
        return path


def generic_model():
    """The shipped model with pfmocap's markers on it, its system built."""
    osim = require_opensim()
    model = osim.Model(str(data_file(MODEL_FILE)))
    model.initSystem()
    joints, bodies = model.getJointSet(), model.getBodySet()
    placed: dict[str, np.ndarray] = {}
    for name, (body, joint) in JOINT_CENTRES.items():
        frame = joints.get(joint).getParentFrame()
        if frame.findBaseFrame().getName() != body:
            raise InputError(f"{MODEL_FILE}: joint {joint} is not on body {body}")
        placed[name] = frame.findTransformInBaseFrame().p().to_numpy()
        _add_marker(osim, model, name, bodies.get(body), placed[name])
    _add_marker(osim, model, "Hip", bodies.get("pelvis"),
                0.5 * (placed["LHip"] + placed["RHip"]))
    _add_marker(osim, model, "Neck", bodies.get("torso"),
                0.5 * (placed["LShoulder"] + placed["RShoulder"]))  # placed on the subject
    for name, body, location in _surface_markers():
        _add_marker(osim, model, name, bodies.get(body), np.asarray(location))
    model.finalizeConnections()
    model.initSystem()
    return model


def _add_marker(osim, model, name: str, body, location: np.ndarray) -> None:
    marker = osim.Marker()
    marker.setName(name)
    marker.setParentFrame(body)
    marker.set_location(osim.Vec3(*map(float, location)))
    model.addMarker(marker)


def _location(model, markers, name: str):
    return [markers.get(name).get_location()[k] for k in range(3)]


def _surface_markers() -> list[tuple[str, str, list[float]]]:
    """Pose2Sim's HALPE_26 surface markers: (name, body, location in it)."""
    text = data_file(SURFACE_MARKER_FILE).read_text()
    found = []
    for name, body, location in re.findall(
            r'<Marker name="(\w+)">.*?<socket_parent_frame>/bodyset/(\w+)</socket_parent_frame>'
            r'.*?<location>([^<]+)</location>', text, flags=re.S):
        if name in SURFACE:
            found.append((name, body, [float(v) for v in location.split()]))
    return found


def marker_positions(model, state=None) -> dict[str, np.ndarray]:
    """Every marker's position in the model's ground (y up), in the default pose unless a
    state is given."""
    state = state if state is not None else model.initSystem()
    model.realizePosition(state)
    markers = model.getMarkerSet()
    return {markers.get(k).getName(): markers.get(k).getLocationInGround(state).to_numpy()
            for k in range(markers.getSize())}


def scale_factors(model, subject: dict[str, np.ndarray]) -> dict[str, float]:
    """Each measurement's factor: the subject's mean marker distance over the model's
    (``subject``: marker → position at rest, any frame)."""
    ours, subject = _with_midpoints(marker_positions(model)), _with_midpoints(subject)
    factors = {}
    for measurement, (pairs, _, _) in MEASUREMENTS.items():
        usable = [(a, b) for a, b in pairs if a in subject and b in subject]
        if not usable:
            continue
        theirs = np.mean([np.linalg.norm(ours[a] - ours[b]) for a, b in usable])
        subjects = np.mean([np.linalg.norm(subject[a] - subject[b]) for a, b in usable])
        factors[measurement] = float(subjects / theirs)
    return factors


def _with_midpoints(markers: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    if {"LShoulder", "RShoulder"} <= markers.keys():
        markers = dict(markers, MidShoulder=0.5 * (markers["LShoulder"] + markers["RShoulder"]))
    return markers


def scaled_model(subject: dict[str, np.ndarray], mass: float = -1.0) -> ScaledModel:
    """The shipped model scaled to a subject's rest markers (metres, any axes): each
    measurement's bodies by its factor on its axes (the pelvis and torso across by the
    hips' and shoulders' widths, the torso along by its height), axes no measurement
    names by the others' mean; done again on the scaled model until the distances agree
    (the torso's height crosses the pelvis)."""
    osim = require_opensim()
    model = generic_model()
    total: dict[str, float] = {}
    for _ in range(SCALING_PASSES):
        factors = scale_factors(model, subject)
        overall = float(np.mean([factors[k] for k in ("thigh", "shank", "arm", "forearm")
                                 if k in factors] or [1.0]))
        per_body: dict[str, np.ndarray] = {}
        for measurement, (_, bodies, axes) in MEASUREMENTS.items():
            if measurement not in factors:
                continue
            total[measurement] = total.get(measurement, 1.0) * factors[measurement]
            for body in bodies:
                xyz = per_body.setdefault(body, np.full(3, np.nan))
                for axis in axes:
                    xyz["xyz".index(axis)] = factors[measurement]
        scales = osim.ScaleSet()
        for body, xyz in per_body.items():
            scale = osim.Scale()
            scale.setSegmentName(body)
            scale.setScaleFactors(osim.Vec3(*np.where(np.isnan(xyz), overall, xyz)))
            scale.setApply(True)
            scales.cloneAndAppend(scale)
        state = model.initSystem()
        model.scale(state, scales, True, mass)
        model.initSystem()
    names = [model.getMarkerSet().get(k).getName()
             for k in range(model.getMarkerSet().getSize())]
    return ScaledModel(model=model, factors=total, marker_names=names)


#: The rest (T-)pose in the model's coordinates: every coordinate 0 but the arms'
#: abduction (arm_add −90°, arms level, as pfmocap's rest pose has them).
REST_POSE = {"arm_add_l": -np.pi / 2, "arm_add_r": -np.pi / 2}
#: The joint-centre markers in the order their joints are placed (parents first).
PLACEMENT_ORDER = ("LHip", "RHip", "LKnee", "RKnee", "LAnkle", "RAnkle", "LToe", "RToe",
                   "SkullBase", "LShoulder", "RShoulder", "LElbow", "RElbow", "LWrist", "RWrist")


def rest_state(model):
    """A state of the model in pfmocap's rest pose (:data:`REST_POSE`)."""
    state = model.initSystem()
    coordinates = model.getCoordinateSet()
    for k in range(coordinates.getSize()):
        coordinate = coordinates.get(k)
        coordinate.setValue(state, float(REST_POSE.get(coordinate.getName(), 0.0)), False)
    model.assemble(state)
    model.realizePosition(state)
    return state


def fit_joint_centres(scaled: ScaledModel, rest: dict[str, np.ndarray]) -> dict[str, float]:
    """Move the model's hip, knee, ankle, toe, neck, shoulder, elbow and wrist joints (their
    locations in the parent bodies) onto the subject's joint centres in the rest pose
    (``rest``: marker → position, OpenSim's frame, any origin), parents first, and their
    markers with them; the pelvis is put where the subject's hips' midpoint is. How far
    each joint moved (m), by marker name."""
    osim = require_opensim()
    model = scaled.model
    state = rest_state(model)
    positions = marker_positions(model, state)
    offset = rest["Hip"] - positions["Hip"] if "Hip" in rest else np.zeros(3)
    moved = {}
    for name in PLACEMENT_ORDER:
        if name not in rest:
            continue
        body_name, joint_name = JOINT_CENTRES[name]
        body = model.getBodySet().get(body_name)
        transform = body.getTransformInGround(state)
        rotation = np.array([[transform.R().get(i, j) for j in range(3)] for i in range(3)])
        origin = transform.p().to_numpy()
        location = rotation.T @ (rest[name] - offset - origin)
        frame = osim.PhysicalOffsetFrame.safeDownCast(
            model.updJointSet().get(joint_name).upd_frames(0))
        moved[name] = float(np.linalg.norm(location - frame.get_translation().to_numpy()))
        frame.set_translation(osim.Vec3(*map(float, location)))
        model.updMarkerSet().get(name).set_location(osim.Vec3(*map(float, location)))
        state = rest_state(model)
    hips = [model.getMarkerSet().get(n).get_location().to_numpy() for n in ("LHip", "RHip")]
    model.updMarkerSet().get("Hip").set_location(osim.Vec3(*map(float, np.mean(hips, 0))))
    model.initSystem()
    return moved


def add_marker_tasks(tasks, names: list[str]) -> None:
    """An IK task for each marker into OpenSim's ``tasks`` (an IKTaskSet), weighted by
    :data:`IK_WEIGHTS`."""
    osim = require_opensim()
    for name in names:
        task = osim.IKMarkerTask()
        task.setName(name)
        task.setWeight(IK_WEIGHTS.get(name, 1.0))
        task.setApply(True)
        tasks.cloneAndAppend(task)


def place_markers(scaled: ScaledModel, rest: dict[str, np.ndarray], folder: Path) -> dict:
    """OpenSim's marker placement on the subject's rest (T-)pose (``rest``: marker →
    position, OpenSim's frame): the model is posed by IK on the rest markers, then each
    marker is moved onto its rest position, so that the differences between pfmocap's
    joint definitions and the model's (its neck sits higher, its shoulder joints nearer
    the midline) are absorbed once, not fought every frame. How far each marker moved on
    its body (m), by name."""
    from pfmocap.io.exports import write_trc

    osim = require_opensim()
    names = [n for n in rest if n in scaled.marker_names]
    markers = scaled.model.getMarkerSet()
    for name in names:
        markers.get(name).set_fixed(name not in PLACED)
    before = {n: markers.get(n).get_location().to_numpy().copy() for n in names}
    static = folder / "static.trc"
    points = np.stack([rest[n] for n in names])[None].repeat(2, axis=0)
    write_trc(static, points, names, 1.0, "m", rotation=np.eye(3))
    placer = osim.MarkerPlacer()
    placer.setApply(True)
    placer.setStaticPoseFileName(str(static))
    times = osim.ArrayDouble()
    times.append(0.0)
    times.append(1.0)
    placer.setTimeRange(times)
    placer.setMoveModelMarkers(True)
    placer.setMaxMarkerMovement(-1.0)
    add_marker_tasks(placer.getIKTaskSet(), names)
    scaled.model.initSystem()
    with quiet_stdout():
        placer.processModel(scaled.model)
    scaled.model.initSystem()
    static.unlink()
    markers = scaled.model.getMarkerSet()
    return {n: float(np.linalg.norm(markers.get(n).get_location().to_numpy() - before[n]))
            for n in names if n in PLACED}
