"""The needle-based body: tubes, blending, the low-dimensional view, and fitting to a mesh."""

import numpy as np
import pytest
import trimesh

from pfmocap.body import load_body_model
from pfmocap.body.needle import CONTROLS, NeedleBodyModel, fit_needles
from pfmocap.errors import InputError
from tests.body.silhouettes import poses, silhouette_agreement


@pytest.fixture(scope="module")
def pca():
    return load_body_model("pca")


@pytest.fixture(scope="module")
def needle():
    return load_body_model("needle")


def test_every_segment_is_a_closed_tube_facing_out(needle):
    beta = needle.default_shape()
    vertices = needle.rest_vertices(beta)
    n, per = needle.vertices_per_segment, 2 * needle.n_stations * needle.n_directions
    for p, segment in enumerate(needle.segments):
        faces = needle.faces[p * per:(p + 1) * per] - p * n
        tube = trimesh.Trimesh(vertices[p * n:(p + 1) * n], faces, process=False)
        assert tube.is_watertight, needle.skeleton.joint_names[segment.joint]
        assert tube.volume > 0  # counter-clockwise seen from outside
    assert len(needle.segments) == needle.skeleton.n_joints


def test_fitted_to_pca_bodies_the_silhouettes_agree(pca):
    rng = np.random.default_rng(11)
    for beta in (pca.default_shape(), rng.normal(size=pca.n_shape)):
        model = fit_needles((pca.rest_vertices(beta), pca.faces), pca.skeleton_for(beta),
                            pca.owners)
        for state in poses(pca.skeleton.layout):
            iou = silhouette_agreement(pca.vertices(beta, state[None])[0], pca.faces,
                                       model.vertices(model.default_shape(), state[None])[0],
                                       model.faces)
            assert min(iou) >= 0.95, iou


def test_the_topology_kept_between_fits_changes_nothing(pca, monkeypatch):
    """Fits on one topology reuse its outer surface and parts (``needle._PARTS``): the same
    needles as fits that find them afresh."""
    from pfmocap.body import needle as needle_module

    beta = np.random.default_rng(3).normal(size=pca.n_shape)

    def fit():
        return fit_needles((pca.rest_vertices(beta), pca.faces), pca.skeleton_for(beta),
                           pca.owners, stations=5, directions=8).needles

    monkeypatch.setattr(needle_module, "_PARTS", {})
    fresh = fit()
    assert len(needle_module._PARTS) == 1
    np.testing.assert_array_equal(fit(), fresh)
    assert len(needle_module._PARTS) == 1


def test_fitting_without_owners_uses_the_nearest_bone(pca):
    beta = pca.default_shape()
    model = fit_needles(trimesh.Trimesh(pca.rest_vertices(beta), pca.faces, process=False),
                        pca.skeleton_for(beta))
    state = np.zeros((1, pca.skeleton.layout.size))
    iou = silhouette_agreement(pca.vertices(beta, state)[0], pca.faces,
                               model.vertices(model.default_shape(), state)[0], model.faces)
    assert min(iou) >= 0.9, iou


def test_a_bent_elbow_moves_the_forearm_and_keeps_the_joint_closed(needle):
    beta = needle.default_shape()
    layout = needle.skeleton.layout
    state = np.zeros((2, layout.size))
    state[1, layout.index("l_elbow.flex")] = np.radians(90)
    rest, bent = needle.vertices(beta, state)
    n = needle.vertices_per_segment
    index = {needle.skeleton.joint_names[s.joint]: p for p, s in enumerate(needle.segments)}
    forearm = slice(index["l_elbow"] * n, (index["l_elbow"] + 1) * n)
    moved = np.linalg.norm(bent - rest, axis=1) > 1e-9
    assert moved[forearm].all()
    for leg in ("l_hip", "l_knee", "r_hip", "r_knee"):
        assert not moved[index[leg] * n:(index[leg] + 1) * n].any()
    # the upper arm's last ring and the forearm's first ring stay together round the elbow
    rings = needle.n_stations * needle.n_directions
    k = needle.n_directions
    upper_end = bent[index["l_shoulder"] * n + rings - k:index["l_shoulder"] * n + rings]
    fore_start = bent[index["l_elbow"] * n:index["l_elbow"] * n + k]
    gap = np.linalg.norm(upper_end.mean(0) - fore_start.mean(0))
    rest_gap = np.linalg.norm(rest[index["l_shoulder"] * n + rings - k:
                                   index["l_shoulder"] * n + rings].mean(0)
                              - rest[index["l_elbow"] * n:index["l_elbow"] * n + k].mean(0))
    assert gap < rest_gap + 0.01


def circular_model(needle, radius=0.05) -> NeedleBodyModel:
    return NeedleBodyModel(needle.skeleton, needle.segments,
                           np.full_like(needle.needles, radius))


def test_radius_and_ellipticity_controls(needle):
    model = circular_model(needle)
    beta = model.default_shape()
    n_lengths = model.skeleton.n_joints - 1
    first = n_lengths  # segment 0: ρ controls, then ε controls
    beta[first:first + CONTROLS] = 0.2
    beta[first + CONTROLS:first + 2 * CONTROLS] = 0.4
    radius, ellipticity = model.ellipses(beta)
    np.testing.assert_allclose(ellipticity[0], 0.4, atol=1e-9)
    np.testing.assert_allclose(ellipticity[1:], 0.0, atol=1e-9)
    r = model.needle_lengths(beta)[0]
    np.testing.assert_allclose(np.sqrt(r.max(axis=1) * r.min(axis=1)), 0.05 * np.exp(0.2),
                               rtol=1e-9)  # the ellipse keeps its area: a·b = (r e^ρ)²
    np.testing.assert_allclose(radius[0], 0.05 * np.exp(0.2), rtol=0.02)
    np.testing.assert_allclose(radius[1:], 0.05, rtol=1e-12)


def test_bone_length_parameters_stretch_the_skeleton_and_segments(needle):
    beta = needle.default_shape()
    knee = needle.skeleton.joint_index("l_knee")  # the thigh bone: l_hip → l_knee
    beta[knee - 1] = np.log(1.2)
    np.testing.assert_allclose(needle.skeleton_for(beta).offsets[knee],
                               1.2 * needle.skeleton.offsets[knee])
    before = needle.measurements(needle.default_shape())
    after = needle.measurements(beta)
    assert after["thigh"] == pytest.approx(before["thigh"] * (1 + 0.2 / 2), rel=1e-6)
    assert after["height"] > before["height"] + 0.02


def test_default_needle_model_is_the_mean_adult(needle, pca):
    m, reference = needle.measurements(needle.default_shape()), pca.measurements(
        pca.default_shape())
    assert abs(m["height"] - reference["height"]) < 0.03
    for key in ("chest_girth", "waist_girth", "hip_girth", "thigh_girth"):
        assert abs(m[key] - reference[key]) < 0.12 * reference[key], key
    samples = needle.shape_prior.sample(np.random.default_rng(0), 3)
    assert samples.shape == (3, needle.n_shape)


def test_resampling_at_the_same_resolution_is_the_identity(needle):
    same = needle.resampled(needle.n_stations, needle.n_directions)
    np.testing.assert_allclose(same.needles, needle.needles, atol=1e-12)


def test_bad_needles_are_refused(needle):
    with pytest.raises(InputError, match="positive"):
        NeedleBodyModel(needle.skeleton, needle.segments, -needle.needles)
    with pytest.raises(InputError, match="segments"):
        NeedleBodyModel(needle.skeleton, needle.segments[:3], needle.needles)
    with pytest.raises(InputError, match="vertices"):
        fit_needles((np.zeros((4, 2)), np.zeros((1, 3), int)), needle.skeleton)
