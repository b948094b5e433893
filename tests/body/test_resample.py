"""Resampling motion in time, against rotations worked out by hand and scipy."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pfmocap.body.resample import resample_states
from pfmocap.body.skeletons import standard
from pfmocap.errors import InputError


def test_halving_the_rate_keeps_every_other_frame():
    skeleton = standard("expmap")
    states = np.random.default_rng(0).normal(0, 0.3, (11, skeleton.layout.size))
    np.testing.assert_allclose(resample_states(skeleton, states, 120, 60), states[::2],
                               atol=1e-12)


def test_rotations_are_slerped_through_the_antipode_and_angles_linearly():
    skeleton = standard("expmap")
    layout = skeleton.layout
    states = np.zeros((2, layout.size))
    shoulder = layout.slices[skeleton.joint_index("l_shoulder")]
    # 170° and -170° about z: the short way between them passes through 180°
    states[:, shoulder] = [[0, 0, np.radians(170)], [0, 0, np.radians(-170)]]
    knee = layout.index("l_knee.flex")
    states[:, knee] = [0.2, 0.6]
    states[:, 0] = [0.0, 1.0]
    middle = resample_states(skeleton, states, 1.0, 2.0)[1]
    angle = Rotation.from_rotvec(middle[shoulder]).magnitude()
    assert angle == pytest.approx(np.pi, abs=1e-9)
    assert middle[knee] == pytest.approx(0.4) and middle[0] == pytest.approx(0.5)


def test_bad_rates_are_refused():
    skeleton = standard("expmap")
    with pytest.raises(InputError, match="positive"):
        resample_states(skeleton, np.zeros((3, skeleton.layout.size)), 0, 60)
