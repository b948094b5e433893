"""Automatic initialisation on a synthetic session, and the command line round trip."""

import json

import numpy as np
import pytest

from pfmocap import cli, pipeline
from pfmocap.body import load_body_model
from pfmocap.errors import InputError
from pfmocap.evaluate import motion_errors
from pfmocap.io.bodytrack import read_poses
from pfmocap.io.results import read_result
from pfmocap.io.session import load_session
from pfmocap.io.subject import read_subject, write_subject
from pfmocap.tracking import TrackerSettings
from pfmocap.tracking.init import (
    find_pose,
    initialise,
    mask_heights,
    posed_hull_top,
    posed_silhouette_height,
    silhouette_height,
    triangulate_mask_centres,
)
from pfmocap.vision.hull import hull_top
from pfmocap.vision.observation import Observation, observe


@pytest.fixture(scope="module")
def session(synthetic_session):
    return synthetic_session(frames=slice(0, 24), fps=30, noise="realistic", seed=4,
                             shape_seed=7, height=1.85)


def test_mask_centres_triangulate_near_the_pelvis(session):
    centre = triangulate_mask_centres(session, observe(session, 0))
    pelvis = session.truth["positions"][0, 0]
    assert np.linalg.norm(centre[:2] - pelvis[:2]) < 0.1
    masks = [None] * 3 + [observe(session, 0).masks[3]]
    with pytest.raises(InputError, match="fewer than two cameras"):
        triangulate_mask_centres(session, Observation(0, observe(session, 0).images, masks))


def test_the_true_body_meets_the_masks_tops(synthetic_session):
    # clean masks are the true body's silhouettes: the heights seen agree to a pixel
    clean = synthetic_session(frames=slice(0, 2), fps=30, noise="clean", shape_seed=3)
    model = load_body_model("pca")
    observation = observe(clean, 0)
    centre = triangulate_mask_centres(clean, observation)
    seen = mask_heights(clean, observation, centre)
    truth = clean.truth
    posed = posed_silhouette_height(clean, model, truth["shape"], truth["states"][0], centre,
                                    list(seen))
    assert len(seen) == 4 and set(posed) == set(seen)
    for c in seen:
        assert abs(seen[c] - posed[c]) < 0.005, (c, seen[c], posed[c])  # measured ≤ 2 mm
    bent = truth["states"][0].copy()
    bent[model.skeleton.dof_indices(["neck"])] += 0.5  # a nod lowers the model's top
    lower = posed_silhouette_height(clean, model, truth["shape"], bent, centre, list(seen))
    assert all(lower[c] < seen[c] - 0.01 for c in seen)


def test_the_masks_hull_closes_over_the_head(synthetic_session, shared_data):
    # clean masks: the hull of the true body's silhouettes is the model's own hull
    clean = synthetic_session(frames=slice(0, 2), fps=30, noise="clean", shape_seed=3)
    model = load_body_model("pca")
    observation = observe(clean, 0)
    centre = triangulate_mask_centres(clean, observation)
    truth = clean.truth
    seen = hull_top(clean.cameras, observation.masks, centre)
    posed = posed_hull_top(clean, model, truth["shape"], truth["states"][0], centre)
    top = model.vertices(truth["shape"], truth["states"][:1])[0][:, 2].max()
    assert abs(seen - posed) <= 0.01 and top - 0.01 < seen < top + 0.05, (seen, posed, top)
    assert hull_top(clean.cameras, [None] * 4, centre) is None
    # bodytrack's cameras all look down from the ceiling: no mask shows the top of the
    # head, but the hull of the FG masks closes 5 cm over the reference pose's (1.72 m)
    folder = shared_data / "bodytrack" / "sequenceB_1"
    session = load_session(folder)
    frame = observe(session, 0)
    centre = triangulate_mask_centres(session, frame)
    assert silhouette_height(session, frame, centre) is None
    primitive = load_body_model("bodytrack", folder / "BodyShapeParameters.txt")
    reference = read_poses(shared_data / "bodytrack" / "reference_output"
                           / "poses_4000p_5l.txt")[0]
    theirs = posed_hull_top(session, primitive, primitive.default_shape(), reference, centre)
    ours = hull_top(session.cameras, frame.masks, centre)
    assert 1.70 < theirs < 1.75 and 0.0 < ours - theirs < 0.08, (ours, theirs)  # 1.725, 1.77


POLISH = 300  # evaluations of the last polish on the mesh (the default's 1,200: a minute)


def test_initialisation_finds_the_subject(session, tmp_path):
    model = load_body_model("pca")
    result = initialise(session, model, frames=[0], n_particles=150, n_layers=6, n_shape=6,
                        rounds=1, progress=False, starts=1, polish=POLISH)
    truth = session.truth
    true_height = model.measurements(truth["shape"])["height"]
    mean_height = model.measurements(model.default_shape())["height"]  # 126 mm off
    error = abs(result.measurements["height"] - true_height)
    # measured 38 mm (polish 300; 15 with the default 1,200, 19 without)
    assert error < 0.5 * abs(mean_height - true_height), error
    skeleton = model.skeleton_for(result.shape)
    joints = skeleton.joint_positions(result.initial_state[None])
    errors = motion_errors(joints, truth["positions"][:1], model.skeleton.joint_names)
    assert errors["mpjpe_mm"] < 100, errors["mpjpe_mm"]  # measured 76 mm (66, 65)
    assert errors["per_joint_mm"]["pelvis"] < 80
    path = write_subject(result, tmp_path / "subject.json")
    again = read_subject(path)
    np.testing.assert_allclose(again.initial_state, result.initial_state)
    assert again.model == "pca" and set(json.loads(path.read_text())) >= {
        "model", "shape", "measurements", "initial_state"}


def test_the_best_first_poses_go_on_and_the_best_subject_is_kept(session, monkeypatch):
    """Every start's first pose is scored; only the CARRIED_STARTS best go on, and of
    those the subject scoring best is kept — not a start whose first pose fell behind,
    however well it would have ended."""
    from pfmocap.tracking import init as init_module

    firsts = {5: -30.0, 1005: -20.0, 2005: -25.0, 3005: -40.0}
    finals = {5: -1.0, 1005: -12.0, 2005: -10.0, 3005: 0.0}
    begun, finished = [], []

    def begin(self, observations, seed, report):
        begun.append(seed)
        return init_module._Begun({0: np.full(2, seed)}, np.random.default_rng(seed)), \
            firsts[seed]

    def finish(self, observations, start, report):
        seed = int(start.states[0][0])
        finished.append(seed)
        return init_module.InitialisationResult("pca", np.full(3, seed), {}, np.zeros(2)), \
            finals[seed]

    monkeypatch.setattr(init_module._StartPlan, "begin", begin)
    monkeypatch.setattr(init_module._StartPlan, "finish", finish)
    model = load_body_model("pca")
    # one after another here: the patched stages do not reach worker processes
    result = initialise(session, model, seed=5, starts=4, n_shape=0, progress=False,
                        workers=1)
    assert init_module.CARRIED_STARTS == 2
    assert begun == [5, 1005, 2005, 3005] and finished == [1005, 2005]
    assert result.shape[0] == 2005 and result.seconds > 0
    with pytest.raises(InputError, match="starts"):
        initialise(session, model, starts=0, progress=False)


@pytest.mark.parametrize(("excesses", "fits"), [((0.05, 0.001), 1), ((0.05, 0.03), 2),
                                                ((0.0015,), 0)])
def test_the_height_corrections_stop_once_the_tops_agree(excesses, fits):
    """Each correction fits the first pose again, unless the masks' tops and the posed
    model's are within HEIGHT_TOLERANCE; at most HEIGHT_ROUNDS corrections."""
    from pfmocap.tracking import init as init_module

    model = load_body_model("pca")
    search = object.__new__(init_module._StartSearch)  # the stages stubbed: no session
    search.model, search.first, search.hull, search.refine_level = model, 0, 1.7, 1
    search.observations = {0: None}
    measured = iter(excesses)
    search._posed_excess = lambda beta, state, seen: (next(measured), 1.7)
    search.likelihood_for = lambda beta, level=None: ("likelihood", beta)
    fitted = []
    search.fit_pose = lambda likelihood, t, state: fitted.append(likelihood) or state
    search.report = lambda message: None
    start = init_module.shape_for_height(model, 1.70)
    beta, likelihood = search.fit_height(start, {0: np.zeros(3)}, "before")
    assert len(fitted) == fits
    assert init_module.HEIGHT_TOLERANCE == 0.002 and init_module.HEIGHT_ROUNDS == 2
    if fits == 0:
        assert likelihood == "before" and np.array_equal(beta, start)
    else:  # taller by the first correction's share, and the likelihood of that shape
        assert model.measurements(beta)["height"] > 1.70 and likelihood[1] is beta


def test_starts_in_processes_find_what_they_find_one_after_another(session):
    model = load_body_model("pca")
    # three starts: the best two first poses go on, their streams carried to the workers
    settings = dict(frames=[0], n_particles=40, n_layers=3, n_shape=4, rounds=1, starts=3,
                    polish=0, progress=False, keypoints=False)
    alone = initialise(session, model, workers=1, **settings)
    spread = initialise(session, model, workers=2, **settings)
    np.testing.assert_array_equal(spread.shape, alone.shape)
    np.testing.assert_array_equal(spread.initial_state, alone.initial_state)


def test_starts_whose_processes_fail_midway_go_on_here(session, monkeypatch, capsys):
    """Workers that die after the first poses: the carried starts finish here, as they
    would have there."""
    import pfmocap.parallel
    from pfmocap.tracking import init as init_module

    class FailingSecondRound:  # runs the first round in this process, then dies
        rounds = 0

        def __init__(self, workers, threads=1):
            pass

        def map(self, function, jobs):
            FailingSecondRound.rounds += 1
            if FailingSecondRound.rounds > 1:
                raise pfmocap.parallel.WorkersFailed("worker 1 of 2 ended with status -9")
            return [function(*job) for job in jobs]

        def close(self, kill=False):
            pass

    model = load_body_model("pca")
    settings = dict(frames=[0], n_particles=30, n_layers=2, n_shape=3, rounds=1, starts=3,
                    polish=0, keypoints=False)
    alone = initialise(session, model, workers=1, progress=False, **settings)
    monkeypatch.setattr(pfmocap.parallel, "WorkerPool", FailingSecondRound)
    rescued = initialise(session, model, workers=2, progress=True, **settings)
    assert FailingSecondRound.rounds == 2 and init_module.CARRIED_STARTS == 2
    assert "the processes failed (worker 1 of 2 ended with status -9)" in capsys.readouterr().out
    np.testing.assert_array_equal(rescued.shape, alone.shape)
    np.testing.assert_array_equal(rescued.initial_state, alone.initial_state)


def test_init_track_eval_from_the_command_line(session, tmp_path, capsys):
    subject, result = tmp_path / "subject.json", tmp_path / "result"
    assert cli.main(["init", str(session.path), "--particles", "60", "--layers", "3",
                     "--starts", "1", "--polish", "0", "--out", str(subject)]) == 0
    assert cli.main(["track", str(session.path), "--subject", str(subject), "--frames", "0:3",
                     "--particles", "60", "--layers", "2", "--out", str(result),
                     "--quiet", "--floor", "--refine", "200", "--heading-check", "2"]) == 0
    capsys.readouterr()
    assert cli.main(["eval", str(result), str(session.path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 3 and {"mpjpe_mm", "pa_mpjpe_mm", "frames_over_100mm",
                                      "per_joint_mm"} <= set(report)
    smoothed = tmp_path / "smoothed"
    assert cli.main(["track", str(session.path), "--subject", str(subject), "--frames", "0:3",
                     "--particles", "60", "--layers", "2", "--out", str(smoothed),
                     "--quiet", "--floor", "--smooth", "--refine", "200",
                     "--heading-check", "2"]) == 0
    raw, smooth = read_result(result), read_result(smoothed)
    assert raw.settings["tracker"]["floor"] is True
    assert raw.settings["tracker"]["heading_check"] == 2
    assert raw.settings["tracker"]["refine_evaluations"] == 200
    # the same run (same seed), then smoothed: the filtered means kept beside
    np.testing.assert_allclose(smooth.arrays["filtered_states"], raw.arrays["states"])
    assert not np.allclose(smooth.arrays["states"], raw.arrays["states"])
    assert "smoothing" in smooth.settings["tracker"] and "filtered_states" not in raw.arrays
    assert cli.main(["track", str(session.path), "--subject", str(subject), "--out",
                     str(result), "--quiet"]) == 1  # the result exists: refused
    assert "already exists" in capsys.readouterr().err
    assert not (tmp_path / "result.partial").exists()
    for option, value in (("--refine", "-1"), ("--heading-check", "-2")):
        with pytest.raises(SystemExit) as stopped:  # refused where parsed
            cli.main(["track", str(session.path), "--subject", str(subject), option, value,
                      "--out", str(tmp_path / "refused"), "--quiet"])
        assert stopped.value.code == 2
        assert f"{option}: must be 0 or more, got {value}" in capsys.readouterr().err
        assert not (tmp_path / "refused").exists()
    with pytest.raises(InputError, match="--refine is a number of evaluations"):
        pipeline.check_track_settings(TrackerSettings(refine_evaluations=-1), 2)
    with pytest.raises(InputError, match="not --strategy sir"):  # they would go unused
        pipeline.check_track_settings(TrackerSettings(strategy="sir", coupling_layers=2), 2)
    pipeline.check_track_settings(TrackerSettings(strategy="sir"), 2)


def test_an_interrupted_track_command_resumes(session, tmp_path, monkeypatch, capsys):
    """Without --subject: the interrupted run's subject is kept beside its checkpoints, so
    running it again initialises nothing and ends where an uninterrupted run does."""
    from pfmocap.tracking import init as init_module
    from pfmocap.tracking import tracker as tracker_module

    monkeypatch.setattr(init_module, "STARTS", 1)
    monkeypatch.setattr(init_module, "POLISH", 0)
    initialised = {"n": 0}
    original_initialise = init_module.initialise

    def counted_initialise(*args, **kwargs):
        initialised["n"] += 1
        return original_initialise(*args, **kwargs)

    monkeypatch.setattr(init_module, "initialise", counted_initialise)
    result, whole = tmp_path / "result", tmp_path / "whole"
    arguments = ["track", str(session.path), "--frames", "0:6", "--particles", "40",
                 "--layers", "2", "--refine", "96", "--quiet"]
    monkeypatch.setattr(pipeline, "CHECKPOINT_EVERY", 2)
    original = tracker_module.Tracker._search
    calls = {"n": 0}

    def interrupted(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(tracker_module.Tracker, "_search", interrupted)
    with pytest.raises(KeyboardInterrupt):
        cli.main(arguments + ["--out", str(result)])
    assert (tmp_path / "result.partial" / "checkpoint.npz").is_file() and not result.exists()
    assert (tmp_path / "result.partial" / "subject.json").is_file()
    monkeypatch.setattr(tracker_module.Tracker, "_search", original)
    capsys.readouterr()
    assert cli.main(arguments + ["--out", str(result)]) == 0
    assert "resuming after frame 4 of 6" in capsys.readouterr().out
    assert initialised["n"] == 1  # the resumed run reused the subject
    assert result.is_dir() and not (tmp_path / "result.partial").exists()
    assert cli.main(arguments + ["--out", str(whole)]) == 0
    np.testing.assert_array_equal(read_result(result).arrays["states"],
                                  read_result(whole).arrays["states"])
    # other settings are another run: its partial work is not mistaken for this one's
    with pytest.raises(KeyboardInterrupt):
        monkeypatch.setattr(tracker_module.Tracker, "_search", interrupted)
        calls["n"] = 0
        cli.main(arguments + ["--out", str(tmp_path / "other")])
    monkeypatch.setattr(tracker_module.Tracker, "_search", original)
    capsys.readouterr()
    assert cli.main(arguments[:-1] + ["--seed", "1", "--quiet", "--out",
                                      str(tmp_path / "other")]) == 0
    assert "resuming" not in capsys.readouterr().out
    # a damaged checkpoint is no dead end: set aside, and the track done again from frame 0
    with pytest.raises(KeyboardInterrupt):
        monkeypatch.setattr(tracker_module.Tracker, "_search", interrupted)
        calls["n"] = 0
        cli.main(arguments + ["--out", str(tmp_path / "damaged")])
    monkeypatch.setattr(tracker_module.Tracker, "_search", original)
    checkpoint = tmp_path / "damaged.partial" / "checkpoint.npz"
    checkpoint.write_bytes(checkpoint.read_bytes()[:200])
    capsys.readouterr()
    assert cli.main(arguments + ["--out", str(tmp_path / "damaged")]) == 0
    assert "set aside as" in capsys.readouterr().err
    np.testing.assert_array_equal(read_result(tmp_path / "damaged").arrays["states"],
                                  read_result(whole).arrays["states"])


def test_a_track_from_another_frame_finds_the_pose_there(session, tmp_path, capsys):
    """A subject initialised on frame 0 does not silently start a track at frame 4 from
    frame 0's pose: the pose is found at frame 4 with the subject's shape."""
    model = load_body_model("pca")
    truth = session.truth
    shape = truth["shape"][:model.n_shape]
    state = find_pose(session, model, shape, 4, n_particles=120, n_layers=5)
    joints = model.skeleton_for(shape).joint_positions(state[None])
    error = motion_errors(joints, truth["positions"][4:5], model.skeleton.joint_names)
    assert error["mpjpe_mm"] < 60, error["mpjpe_mm"]
    subject = tmp_path / "subject.json"
    assert cli.main(["init", str(session.path), "--particles", "40", "--layers", "2",
                     "--starts", "1", "--polish", "0", "--out", str(subject)]) == 0
    assert list(read_subject(subject).frame_states) == [0]
    capsys.readouterr()
    assert cli.main(["track", str(session.path), "--subject", str(subject), "--frames",
                     "4:6", "--particles", "40", "--layers", "2", "--refine", "0",
                     "--quiet", "--out", str(tmp_path / "result")]) == 0
    assert "initialised on frame 0, not 4: finding its pose at frame 4" \
        in capsys.readouterr().out
    kept = read_result(tmp_path / "result").settings["subject"]["frame_states"]
    assert set(kept) == {"0", "4"}


def test_the_starts_are_compared_at_full_resolution(session):
    from pfmocap.likelihood import tracking_likelihood
    from pfmocap.tracking import init as init_module
    from pfmocap.tracking.floor import FloorContact

    model = load_body_model("pca")
    truth = session.truth
    beta = truth["shape"][:model.n_shape].copy()
    observations = {t: observe(session, t) for t in (0, 2)}
    states = {t: truth["states"][t] for t in (0, 2)}
    score = init_module.subject_score(session, model, beta, states, observations, 10)
    exact = tracking_likelihood(model, beta, session.cameras, 0)
    floor = FloorContact(exact.chain, exact.skeleton)
    by_hand = sum(exact.log_likelihood(states[t][None], observations[t])[0]
                  + floor.log_prior(states[t][None])[0] for t in (0, 2)) \
        - 0.5 * beta[:10] @ beta[:10]
    assert init_module.SELECT_LEVEL == 0
    assert score == pytest.approx(by_hand, abs=1e-9)
    moved = {t: s.copy() for t, s in states.items()}
    moved[0][0] += 0.05  # the first frame's pose 5 cm aside scores lower
    assert init_module.subject_score(session, model, beta, moved, observations, 10) < score


def taller_than_the_truth(session, model, first: float):
    """The truth's shape, its first 10 components only, the first raised by ``first``;
    the true height; frame 0's observation, by frame."""
    truth = session.truth
    wrong = truth["shape"][:model.n_shape].copy()
    wrong[10:] = 0.0
    wrong[0] += first
    return wrong, model.measurements(truth["shape"])["height"], {0: observe(session, 0)}


def test_the_kept_shape_is_refined_on_rings_linearised_about_it(session):
    from pfmocap.tracking import init as init_module

    model = load_body_model("pca")
    truth = session.truth
    wrong, true_height, observations = taller_than_the_truth(session, model, 0.8)
    subject = init_module.InitialisationResult(
        "pca", wrong, model.measurements(wrong), truth["states"][0], {0: truth["states"][0]})
    score = init_module.subject_score(session, model, wrong, subject.frame_states,
                                      observations, 10)
    refined = init_module.refine_shape_locally(session, model, subject, observations, 10,
                                               score, np.random.default_rng(0), 60, 3, 1)
    before = abs(subject.measurements["height"] - true_height)
    after = abs(refined.measurements["height"] - true_height)
    print(f"height error {1000 * before:.0f} -> {1000 * after:.0f} mm")
    assert refined is not subject and after < 0.5 * before
    assert init_module.subject_score(session, model, refined.shape, refined.frame_states,
                                     observations, 10) > score
    np.testing.assert_array_equal(refined.shape[10:], wrong[10:])  # only the first 10
    # kept only where the score rises: against an unbeatable score the subject stays
    assert init_module.refine_shape_locally(session, model, subject, observations, 10,
                                            np.inf, np.random.default_rng(0), 60, 3,
                                            1) is subject


def test_the_polish_on_the_mesh_moves_a_wrong_pair_towards_the_truth(session):
    from pfmocap.likelihood.mesh import MeshLikelihood
    from pfmocap.tracking.polish import polish_subject

    model = load_body_model("pca")
    truth = session.truth
    wrong, true_height, observations = taller_than_the_truth(session, model, 0.4)
    pose = truth["states"][0].copy()
    pose[2] += 0.02
    pose[6:] += 0.05
    shape, states, before, after = polish_subject(session, model, wrong, {0: pose},
                                                  observations, 10, 600, seed=0)
    mesh = MeshLikelihood(model, session.cameras, 0)
    assert after > before
    assert mesh.log_likelihood(shape, states[0][None], observations[0])[0] > \
        mesh.log_likelihood(wrong, pose[None], observations[0])[0]
    height_before = abs(model.measurements(wrong)["height"] - true_height)
    height_after = abs(model.measurements(shape)["height"] - true_height)
    print(f"height error {1000 * height_before:.0f} -> {1000 * height_after:.0f} mm")
    assert height_after < height_before
    np.testing.assert_array_equal(shape[10:], wrong[10:])
    # the mesh's score at the truth beats the wrong pair's
    assert mesh.log_likelihood(truth["shape"], truth["states"][:1], observations[0])[0] > \
        mesh.log_likelihood(wrong, pose[None], observations[0])[0]


def test_a_negative_polish_is_refused_by_name(session, capsys):
    with pytest.raises(SystemExit):
        cli.main(["init", str(session.path), "--polish", "-5", "--out", "x.json"])
    assert "--polish: must be 0 or more, got -5" in capsys.readouterr().err
    with pytest.raises(InputError, match="polish must be 0"):
        initialise(session, load_body_model("pca"), polish=-5, progress=False)
