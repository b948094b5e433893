"""OpenSim: the shipped model's markers at its joints, its scaling to the subject, and
OpenSim's IK of known motions — against the flexions worked out from the joint centres by
hand, and a tracked motion's against its truth's."""

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("opensim", reason="the opensim package is not installed "
                                      "(pip install 'pfmocap[opensim]'; make test installs it)")

from pfmocap import cli  # noqa: E402
from pfmocap.body import load_body_model  # noqa: E402
from pfmocap.body.markers import virtual_markers  # noqa: E402
from pfmocap.osim.kinematics import (  # noqa: E402
    COMPARED,
    angles_against,
    joint_centre_flexions,
    opensim_folder,
    read_storage,
    to_opensim,
)
from pfmocap.osim.model import (  # noqa: E402
    FLEXIONS,
    JOINT_CENTRES,
    generic_model,
    marker_positions,
    scaled_model,
)


def as_result(path, shape, states):
    return SimpleNamespace(path=path, arrays={"shape": shape, "states": states})


@pytest.fixture(scope="module")
def moving(synthetic_session):
    """2 s of CMU 131_01 at 60 Hz (knees 1–120°, elbows 30–140°) and the pca model."""
    session = synthetic_session(frames=slice(120, 360), fps=60)
    return session, load_body_model(str(session.truth["model"]))


@pytest.fixture(scope="module")
def truth_run(moving, tmp_path_factory):
    session, model = moving
    truth = session.truth
    out = tmp_path_factory.mktemp("opensim") / "truth"
    return opensim_folder(as_result(session.path, truth["shape"], truth["states"]), model,
                          session.fps, out)


def test_the_joint_markers_sit_at_the_models_joints():
    model = generic_model()
    for name, (body, joint) in JOINT_CENTRES.items():
        frame = model.getJointSet().get(joint).getParentFrame()
        marker = model.getMarkerSet().get(name)
        assert marker.getParentFrame().getName() == body
        np.testing.assert_allclose(marker.get_location().to_numpy(),
                                   frame.findTransformInBaseFrame().p().to_numpy())


def test_scaling_gives_the_model_the_subjects_lengths_and_widths():
    pca = load_body_model("pca")
    beta = pca.shape_prior.sample(np.random.default_rng(3), 1)[0]
    rest = virtual_markers(pca, beta, np.zeros((1, pca.skeleton.layout.size)))
    subject = {n: to_opensim(rest.positions[0, k]) for k, n in enumerate(rest.names)}
    placed = marker_positions(scaled_model(subject).model)
    for a, b in (("LHip", "LKnee"), ("RKnee", "RAnkle"), ("LShoulder", "LElbow"),
                 ("RElbow", "RWrist"), ("LHip", "RHip"), ("LShoulder", "RShoulder")):
        ours = np.linalg.norm(subject[a] - subject[b])
        assert np.linalg.norm(placed[a] - placed[b]) == pytest.approx(ours, abs=0.002), (a, b)


def test_ik_of_a_known_motion_follows_its_flexions(moving, truth_run):
    session, model = moving
    truth = session.truth
    assert {p.name for p in truth_run.out.iterdir()} >= {
        "markers.trc", "model_scaled.osim", "ik.mot", "ik_marker_errors.sto"}
    assert np.median(truth_run.rms_error) < 0.02  # measured 11.6 mm (most the head and neck)
    mot = read_storage(truth_run.files["mot"])
    assert len(mot["time"]) == len(truth["states"])
    by_hand = joint_centre_flexions(virtual_markers(model, truth["shape"], truth["states"]))
    for coordinate in FLEXIONS:
        difference = mot[coordinate] - by_hand[coordinate]
        # the model's zero is its own (its knee's and elbow's axes are not the lines between
        # pfmocap's joint centres: measured −8.6° and +10.4°); the motion is the same
        assert abs(np.mean(difference)) < 15, coordinate
        assert np.std(difference) < 5, (coordinate, np.std(difference))  # measured 0.9–3.7°
        assert np.ptp(by_hand[coordinate]) > 40  # the clip bends it


def test_a_tracked_motions_angles_are_as_near_the_truths_as_its_joints_allow(moving,
                                                                             tmp_path):
    """OpenSim's IK adds no error of its own: the tracked motion's knee and elbow flexions
    differ from the truth's IK by what its joint centres' flexions differ from the truth's
    (measured: 5–11° a joint at 30 mm MPJPE, 30 frames of 200 particles; the IK within
    0.5° of that)."""
    from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood

    session, model = moving
    truth = session.truth
    likelihood = tracking_likelihood(model, truth["shape"], session.cameras)
    settings = TrackerSettings(strategy="hierarchical", n_particles=200, n_layers=3,
                               refine_evaluations=300)
    frames = range(30)
    tracked = Tracker(model, truth["shape"], likelihood, settings).track(
        session, truth["states"][0], frames=frames, progress=False).states
    true = truth["states"][:len(frames)]
    run = opensim_folder(as_result(tmp_path, truth["shape"], tracked), model, session.fps,
                         tmp_path / "tracked")
    reference = opensim_folder(as_result(session.path, truth["shape"], true), model,
                               session.fps, tmp_path / "truth")
    rmse = angles_against(run, reference)
    assert set(rmse) == {*COMPARED, "mean"}
    ours = joint_centre_flexions(virtual_markers(model, truth["shape"], tracked))
    theirs = joint_centre_flexions(virtual_markers(model, truth["shape"], true))
    for coordinate in FLEXIONS:
        by_hand = np.sqrt(np.mean((ours[coordinate] - theirs[coordinate]) ** 2))
        assert rmse[coordinate] < by_hand + 2.0, (coordinate, rmse[coordinate], by_hand)
    assert rmse["mean"] < 15.0, rmse


def test_the_cli_writes_the_folder_and_refuses_another_folder(moving, truth_run, tmp_path,
                                                              capsys):
    from pfmocap.io.results import write_result
    from pfmocap.tracking.tracker import TrackResult

    session, model = moving
    truth = session.truth
    states = truth["states"][:5]
    skeleton = model.skeleton_for(truth["shape"])
    result = TrackResult(frames=np.arange(5), states=states, best=states,
                         joints=skeleton.joint_positions(states), log_likelihood=np.zeros(5),
                         ess=np.ones(5), spread_mm=np.zeros((5, skeleton.n_joints)))
    path = write_result(tmp_path / "result", result, truth["shape"], skeleton.joint_names,
                        "pca", {"fps": session.fps})
    out = tmp_path / "osim"
    assert cli.main(["opensim", str(path), "--out", str(out), "--session",
                     str(session.path)]) == 0
    printed = capsys.readouterr().out
    assert "marker RMS" in printed and "against the truth" in printed
    assert (out / "summary.json").is_file() and (out / "truth" / "ik.mot").is_file()
    other = tmp_path / "someone-elses"
    other.mkdir()
    assert cli.main(["opensim", str(path), "--out", str(other), "--overwrite"]) == 1
    assert "not a pfmocap opensim folder pfmocap wrote" in capsys.readouterr().err
    trc = tmp_path / "motion.trc"
    assert cli.main(["export", str(path), "--format", "trc", "--out", str(trc)]) == 0
    import opensim

    table = opensim.TimeSeriesTableVec3(str(trc))  # OpenSim's own reader
    assert table.getTableMetaDataString("Units") == "m" and table.getNumRows() == 5
    labels = list(table.getColumnLabels())
    assert {"LKnee", "Head", "RHeel"} <= set(labels)
    knee = table.getDependentColumn("LKnee")[0]
    ours = skeleton.joint_positions(states[:1])[0, skeleton.joint_index("l_knee")]
    np.testing.assert_allclose([knee[0], knee[1], knee[2]], [ours[0], ours[2], -ours[1]],
                               atol=1e-6)  # Y up
    mot = tmp_path / "motion.mot"
    assert cli.main(["export", str(path), "--format", "mot", "--out", str(mot)]) == 0
    assert "knee_angle_r" in mot.read_text()
