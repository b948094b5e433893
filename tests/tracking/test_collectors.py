"""What the tracker keeps of each frame: its collectors, default and added."""

import numpy as np
import pytest

from pfmocap.errors import InputError
from pfmocap.tracking import Tracker, TrackerSettings
from pfmocap.tracking.collectors import EffectiveSampleSize, JointSpread, TrackedFrame
from tests.tracking.resuming import stopped_then_resumed


class LargestWeight:
    """A user's own collector: the largest normalised weight of each frame."""

    name = "largest_weight"

    def collect(self, frame):
        return float(frame.weights.max())


class SampledRoots:
    """Another: the first three particles' root translations (an array a frame)."""

    name = "roots"

    def collect(self, frame):
        return frame.poses[:3, :3].copy()


def test_the_default_collectors_by_hand():
    """Mean, ESS and spread of a weighted sample of two poses, worked out by hand."""
    from pfmocap.body.skeletons import standard

    skeleton = standard()
    poses = np.zeros((2, skeleton.layout.size))
    poses[1, 0] = 0.3  # the second 30 cm along x
    frame = TrackedFrame(0, poses, np.array([0.75, 0.25]), poses[0], None)
    np.testing.assert_allclose(frame.mean[:3], [0.075, 0.0, 0.0])
    assert EffectiveSampleSize().collect(frame) == pytest.approx(1.0 / (0.75 ** 2 + 0.25 ** 2))
    # every joint moves by 0.3 m: the weighted RMS from the mean is 0.3 √(0.75 · 0.25)
    spread = JointSpread(skeleton).collect(frame)
    np.testing.assert_allclose(spread, 300.0 * np.sqrt(0.75 * 0.25))


def test_added_collectors_come_back_and_survive_a_checkpoint(setup, tmp_path):
    session, model, likelihood = setup
    truth = session.truth
    settings = TrackerSettings(strategy="annealed", n_particles=40, n_layers=2,
                               refine_evaluations=0, seed=2)
    extra = [LargestWeight(), SampledRoots()]
    whole = Tracker(model, truth["shape"], likelihood, settings, collectors=extra).track(
        session, truth["states"][0], frames=range(6), progress=False)
    plain = Tracker(model, truth["shape"], likelihood, settings).track(
        session, truth["states"][0], frames=range(6), progress=False)
    assert set(whole.extra) == {"largest_weight", "roots"} and plain.extra == {}
    assert whole.extra["largest_weight"].shape == (6,)
    assert whole.extra["roots"].shape == (6, 3, 3)
    assert np.all((whole.extra["largest_weight"] >= 1.0 / 40)
                  & (whole.extra["largest_weight"] <= 1.0))
    np.testing.assert_array_equal(whole.states, plain.states)  # collecting changes nothing

    tracker = Tracker(model, truth["shape"], likelihood, settings, collectors=extra)
    resumed = stopped_then_resumed(tracker, session, truth["states"][0], range(6), 3,
                                   tmp_path / "checkpoint.npz")
    for name in ("largest_weight", "roots"):
        np.testing.assert_array_equal(resumed.extra[name], whole.extra[name])
    with pytest.raises(InputError, match="same name"):
        Tracker(model, truth["shape"], likelihood, settings, collectors=[EffectiveSampleSize()])
