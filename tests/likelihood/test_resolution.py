"""Resolution independence: each camera's extra pyramid levels from its pixels a metre where
the cameras look (0 on the benchmark's humaneva4 rigs, 1 and 2 on the same rigs at twice
and four times the resolution), and a likelihood at level L on a rig of twice or four
times the resolution scoring as on the rig itself at level L: at levels 0–3, over 12
poses whose scores span 48–77, within 1.3 (×2) and 1.7 (×4), the truth's the most off
(the finer rendering halved is not the coarser one at the outline), correlations
≥ 0.9990 (×2) and ≥ 0.9989 (×4)."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.geometry.camera import Camera, CameraRig
from pfmocap.geometry.rigs import named_rig
from pfmocap.likelihood.mesh import MeshLikelihood
from pfmocap.likelihood.silhouette_edge import (
    SilhouetteEdgeLikelihood,
    SilhouetteEdgeSettings,
    axes_meeting_point,
    extra_levels,
    pixels_per_metre,
)
from pfmocap.vision.observation import Observation
from pfmocap.vision.raster import rasterise

#: the focal lengths (px) of the benchmark's synthetic humaneva4 sessions, each zoomed in to
#: fit its motion (131_01, 01_01, bow: 739, 797, 931), and the rig's own default (525)
BENCHMARK_FOCALS = (739.0, 797.0, 931.0, 524.8)


def scaled(cameras: CameraRig, factor: int) -> CameraRig:
    """The same cameras with ``factor`` times the pixels across (pixel centres kept: a
    level-0 pixel u becomes factor · (u + 0.5) − 0.5)."""
    out = []
    for camera in cameras:
        K = camera.K.copy()
        K[:2, :2] *= factor
        K[:2, 2] = factor * (K[:2, 2] + 0.5) - 0.5
        out.append(Camera(camera.name, (factor * camera.size[0], factor * camera.size[1]), K,
                          camera.distortion, camera.R, camera.t))
    return CameraRig(out)


@pytest.mark.parametrize("focal", BENCHMARK_FOCALS)
def test_the_benchmark_rigs_have_no_extra_levels_and_scaled_ones_one_and_two(focal):
    rig = named_rig("humaneva4", focal=focal)
    np.testing.assert_allclose(axes_meeting_point(rig), [0.0, 0.0, 1.0], atol=1e-9)
    assert extra_levels(rig) == (0, 0, 0, 0)
    if focal != 524.8:  # the default's twice is 255 px a metre: as the benchmark's
        assert extra_levels(scaled(rig, 2)) == (1, 1, 1, 1)
        assert extra_levels(scaled(rig, 4)) == (2, 2, 2, 2)


def test_cameras_of_different_scales_get_their_own_levels_never_negative():
    rig = named_rig("humaneva4", focal=760.0)
    mixed = CameraRig([rig[0], scaled(rig, 2)[1], scaled(rig, 4)[2],
                       Camera(rig[3].name, rig[3].size, np.diag([200.0, 200.0, 1.0]) +
                              np.array([[0, 0, 327.5], [0, 0, 244.5], [0, 0, 0]]),
                              R=rig[3].R, t=rig[3].t)])
    assert extra_levels(mixed) == (0, 1, 2, 0)
    ratio = pixels_per_metre(mixed) / pixels_per_metre(rig)
    np.testing.assert_allclose(ratio[:3], [1.0, 2.0, 4.0], rtol=1e-9)


def test_parallel_axes_meet_nowhere_and_fall_back_on_the_reference_depth():
    cameras = CameraRig([Camera.look_at(f"cam{k}", (x, -4.0, 1.0), (x, 0.0, 1.0), (656, 490),
                                        1600.0) for k, x in enumerate((0.0, 1.0))])
    assert axes_meeting_point(cameras) is None
    assert extra_levels(cameras) == (1, 1)  # 1600 px over 4.12 m: 388 px a metre


@pytest.fixture(scope="module")
def scenes():
    """A pose rendered by the humaneva4 rig and by the same rig at twice and four times the
    resolution."""
    model = load_body_model("pca")
    beta = model.default_shape()
    skeleton = model.skeleton_for(beta)
    state = skeleton.rest_state()
    vertices = model.vertices(beta, state[None])[0]
    out = {}
    for factor in (1, 2, 4):
        cameras = scaled(named_rig("humaneva4", focal=760.0), factor)
        images, masks = [], []
        for camera in cameras:
            mask = rasterise(camera.project(vertices), model.faces, camera.size)
            picture = np.full(mask.shape, 70, np.uint8)
            picture[mask] = 180
            images.append(picture)
            masks.append(mask)
        out[factor] = cameras, Observation(0, images, masks)
    return model, beta, skeleton, state, out


def test_a_likelihood_at_twice_the_resolution_scores_as_at_the_reference(scenes):
    model, beta, skeleton, state, rigs = scenes
    rng = np.random.default_rng(0)
    states = skeleton.layout.clip(state + rng.normal(0.0, 0.04, (12, skeleton.layout.size)))
    states[0] = state
    for level in (0, 1, 2, 3):
        scores = {}
        for factor, (cameras, observation) in rigs.items():
            likelihood = SilhouetteEdgeLikelihood(model, beta, cameras,
                                                  SilhouetteEdgeSettings(level=level))
            assert likelihood.settings.extra_levels == ({1: 0, 2: 1, 4: 2}[factor],) * 4
            maps = likelihood.maps(observation)
            assert [tuple(s) for s in maps.sizes] == [((656 + 2 ** level - 1) // 2 ** level,
                                                       (490 + 2 ** level - 1) // 2 ** level)] * 4
            scores[factor] = likelihood.log_likelihood(states, observation)
        assert np.ptp(scores[1]) > 40.0
        for factor, tolerance in ((2, 1.5), (4, 2.0)):
            np.testing.assert_allclose(scores[factor], scores[1], atol=tolerance)
            assert np.corrcoef(scores[factor], scores[1])[0, 1] > 0.998
            assert np.argmax(scores[factor]) == np.argmax(scores[1]) == 0
        at_level = SilhouetteEdgeLikelihood(model, beta, rigs[2][0]).at_level(level)
        assert at_level.settings.camera_levels(4) == (level + 1,) * 4


def test_the_mesh_likelihood_too(scenes):
    model, beta, skeleton, state, rigs = scenes
    states = np.stack([state, state + np.r_[0.05, np.zeros(skeleton.layout.size - 1)]])
    scores = {factor: MeshLikelihood(model, cameras, level=1).log_likelihood(beta, states,
                                                                             observation)
              for factor, (cameras, observation) in rigs.items() if factor < 4}
    np.testing.assert_allclose(scores[2], scores[1], atol=1.5)  # the truth −7.4 / −8.6
    assert scores[2][0] > scores[2][1]
