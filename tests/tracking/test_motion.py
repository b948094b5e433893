"""Motion models: noise scales by hand, draws' statistics, joint limits kept."""

import numpy as np
import pytest

from pfmocap.body.skeletons import standard
from pfmocap.errors import InputError
from pfmocap.tracking.motion import ConstantVelocity, RandomWalk, noise_scales


@pytest.fixture(scope="module")
def skeleton():
    return standard("expmap")


def test_noise_scales_by_hand(skeleton):
    sigma = noise_scales(skeleton, fps=60.0)
    layout = skeleton.layout
    assert sigma[layout.index("l_elbow.flex")] == pytest.approx(6.0 / 60)
    assert sigma[0] == pytest.approx(1.0 / 60)  # the root's translation, m a frame
    assert sigma[3] == pytest.approx(1.5 / 60)
    with pytest.raises(InputError, match="fps"):
        noise_scales(skeleton, fps=0)


def test_random_walk_steps_have_the_noise_and_keep_the_limits(skeleton):
    rng = np.random.default_rng(0)
    for limits in ("reflect", "clip", "reject"):
        walk = RandomWalk(skeleton, fps=30.0, limits=limits)
        start = np.repeat(skeleton.rest_state(1), 20000, axis=0)
        steps = walk.step(rng, start)
        layout = skeleton.layout
        assert np.all(steps >= layout.lower) and np.all(steps <= layout.upper)
        free = np.isinf(layout.lower) & np.isinf(layout.upper)
        np.testing.assert_allclose((steps - start)[:, free].std(axis=0), walk.sigma[free],
                                   rtol=0.05)
    with pytest.raises(InputError, match="limits"):
        RandomWalk(skeleton, 30.0, limits="bounce")


def test_constant_velocity_keeps_moving(skeleton):
    rng = np.random.default_rng(1)
    model = ConstantVelocity(skeleton, fps=60.0, scale=0.01)
    d = skeleton.layout.size
    states = model.start(skeleton.rest_state(), 500, rng, spread=0.0)
    states[:, d] = 0.02  # 2 cm a frame along x
    for _ in range(5):
        states = model.step(rng, states)
    assert model.pose(states)[:, 0].mean() == pytest.approx(0.10, abs=0.005)
