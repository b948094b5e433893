"""Foreground masks against a synthetic session's exact silhouettes, and by construction."""

import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.io.session import load_session
from pfmocap.synth.generate import truth_silhouettes
from pfmocap.vision.foreground import (
    VideoBackground,
    fill_holes,
    median_background,
    subtract_background,
)
from pfmocap.vision.observation import observe
from pfmocap.vision.raster import intersection_over_union


@pytest.fixture(scope="module")
def realistic(synthetic_session):
    return synthetic_session(frames=slice(40, 52), fps=30, noise="realistic", seed=2,
                             shape_seed=4)


def test_subtraction_from_a_plate_finds_the_silhouettes(realistic):
    for t in range(realistic.n_frames):
        exact = truth_silhouettes(realistic, t)
        for c in range(len(realistic.cameras)):
            found = subtract_background(realistic.frame(t, c), realistic.background(c))
            assert intersection_over_union(found, exact[c]) >= 0.9, (t, c)


def test_observation_takes_the_session_masks_or_subtracts(realistic):
    auto = observe(realistic, 1)
    assert auto.n_cameras == 4 and auto.images[0].ndim == 2
    np.testing.assert_array_equal(auto.masks[0], realistic.mask(1, 0))
    subtracted = observe(realistic, 1, masks="background")
    assert 0.8 < intersection_over_union(subtracted.masks[0], auto.masks[0]) < 1.0
    calls = []
    for _ in range(3):
        auto.derived("twice", 0, lambda: calls.append(1) or np.zeros(3))
    assert len(calls) == 1  # derived maps are computed once
    with pytest.raises(InputError, match="masks must be"):
        observe(realistic, 0, masks="magic")


def test_bodytrack_observation_reads_its_masks(shared_data):
    session = load_session(shared_data / "bodytrack" / "sequenceB_1")
    observation = observe(session, 0)
    assert all(m is not None and 0.01 < m.mean() < 0.3 for m in observation.masks)


def moving_square_video(n=40, size=(60, 80)):
    rng = np.random.default_rng(0)
    scene = rng.integers(60, 200, size + (3,)).astype(np.uint8)
    frames, truths = [], []
    for k in range(n):
        frame, truth = scene.copy(), np.zeros(size, bool)
        x = 5 + k
        truth[20:40, x:x + 15] = True
        frame[truth] = (20, 30, 240)
        frames.append(frame)
        truths.append(truth)
    return scene, frames, truths


def test_the_median_of_a_video_is_its_empty_scene():
    scene, frames, _ = moving_square_video()
    np.testing.assert_array_equal(median_background(frames[::4]), scene)


def test_mog2_and_knn_find_what_enters_a_learnt_scene():
    scene, frames, truths = moving_square_video()
    rng = np.random.default_rng(1)
    for method in ("mog2", "knn"):
        subtractor = VideoBackground(method, history=20)
        for _ in range(25):  # the empty scene, with a little sensor noise
            noisy = np.clip(scene + rng.normal(0, 2, scene.shape), 0, 255).astype(np.uint8)
            subtractor.apply(noisy)
        found = subtractor.apply(frames[-1], learning_rate=0.0)
        assert intersection_over_union(found, truths[-1]) > 0.9, method


def test_a_shadow_is_not_foreground_but_a_person_is():
    plate = np.full((50, 50, 3), (90, 140, 180), np.uint8)
    frame = plate.copy()
    frame[5:25, 5:45] = (plate[5:25, 5:45] * 0.6).astype(np.uint8)  # a shadow: darker, same hue
    frame[30:48, 10:40] = (200, 40, 40)  # a blue shirt
    found = subtract_background(frame, plate)
    assert not found[5:25].any() and found[31:47, 11:39].all()


def test_small_holes_are_filled_but_not_the_gap_between_legs():
    mask = np.zeros((60, 60), bool)
    mask[5:55, 10:50] = True
    mask[20:22, 20:22] = False  # noise
    mask[30:50, 25:35] = False  # the gap between two legs, closed at the feet
    filled = fill_holes(mask, max_area=50)
    assert filled[20:22, 20:22].all() and not filled[30:50, 25:35].any()
