"""The mesh's silhouette+edge likelihood against the plain whole-picture computation."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.likelihood.mesh import MeshLikelihood
from pfmocap.likelihood.silhouette_edge import (
    SilhouetteEdgeSettings,
    camera_errors,
    level_maps,
    level_pixels,
)
from pfmocap.vision.observation import observe
from pfmocap.vision.raster import rasterise


@pytest.fixture(scope="module")
def session(synthetic_session):
    return synthetic_session(frames=slice(0, 4), fps=10, noise="clean", seed=2, shape_seed=3)


def plain(model, beta, state, session, observation, level, floor_sigma):
    settings = SilhouetteEdgeSettings(level=level)
    maps = level_maps(observation, settings)
    vertices = model.vertices(beta, state[None])[0]
    total = 0.0
    for c, camera in enumerate(session.cameras):
        h, w = maps.masks[c].shape
        silhouette = rasterise(level_pixels(camera.project(vertices), level), model.faces,
                               (w, h))
        outside, uncovered, chamfer = camera_errors(silhouette, maps.masks[c],
                                                    maps.edge_distance[c], settings)
        total += outside + uncovered + settings.edge_weight * chamfer
    return -settings.sharpness * total - 0.5 * (vertices[:, 2].min() / floor_sigma) ** 2


@pytest.mark.parametrize("level", [0, 1])
def test_the_cropped_score_is_the_whole_pictures(session, level):
    model = load_body_model("pca")
    truth = session.truth
    observation = observe(session, 0)
    states = truth["states"][0] + np.array([[0.0], [0.03], [-0.08]]) * \
        np.r_[np.ones(3), np.zeros(len(truth["states"][0]) - 3)]  # moved 0, 3, −8 cm
    likelihood = MeshLikelihood(model, session.cameras, level, floor_sigma=0.015)
    scores = likelihood.log_likelihood(truth["shape"], states, observation)
    expected = [plain(model, truth["shape"], s, session, observation, level, 0.015)
                for s in states]
    np.testing.assert_allclose(scores, expected, rtol=1e-12, atol=1e-12)
    assert scores[0] > scores[1] > scores[2]  # the truth best, further worse


def test_the_pca_surface_is_closed():
    # the likelihood rasterises only the triangles turned one way, which covers the
    # silhouette of a closed surface only
    import trimesh

    model = load_body_model("pca")
    surface = trimesh.Trimesh(model.vertices(model.default_shape(),
                                             model.skeleton.rest_state(1))[0],
                              model.faces, process=False)
    assert surface.is_watertight and surface.is_winding_consistent


def test_surfaces_of_different_shapes_score_together_as_alone(session):
    # the polish scores a generation of shapes at once, in threads
    model = load_body_model("pca")
    truth = session.truth
    observation = observe(session, 0)
    likelihood = MeshLikelihood(model, session.cameras, 1, floor_sigma=0.015)
    shapes = truth["shape"] + np.array([[0.0], [0.8], [-0.8]]) * np.eye(len(truth["shape"]))[0]
    surfaces = np.stack([model.vertices(shape, truth["states"][0][None])[0] for shape in shapes])
    together = likelihood.log_likelihood_of_surfaces(surfaces, observation)
    alone = [likelihood.log_likelihood(shape, truth["states"][0][None], observation)[0]
             for shape in shapes]
    np.testing.assert_array_equal(together, alone)
    assert together[0] > max(together[1:])  # the true shape scores best
