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
    posed_in_threads = likelihood.log_likelihood_of_shapes(
        shapes, np.repeat(truth["states"][0][None], len(shapes), axis=0), observation)
    np.testing.assert_allclose(posed_in_threads, together, rtol=1e-12)


def test_the_edges_of_a_tetrahedron():
    from pfmocap.likelihood.mesh import mesh_edges

    faces = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])  # wound outwards
    vertices, across = mesh_edges(faces)
    assert len(vertices) == 6  # each of the six edges once
    assert {tuple(sorted(e)) for e in vertices.tolist()} == \
        {(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)}
    for (a, b), (f, g) in zip(vertices, across, strict=True):
        runs = {(faces[k, i], faces[k, (i + 1) % 3]) for k in (f, g) for i in range(3)}
        assert (a, b) in {(faces[f, i], faces[f, (i + 1) % 3]) for i in range(3)}
        assert (b, a) in {(faces[g, i], faces[g, (i + 1) % 3]) for i in range(3)}
        assert f != g and len(runs) == 6


@pytest.mark.parametrize("faces", [
    [[0, 2, 1], [0, 1, 3], [1, 2, 3]],  # a face missing: open
    [[0, 1, 2], [0, 1, 3], [1, 2, 3], [2, 0, 3]],  # one face wound the other way
], ids=["open", "inconsistent"])
def test_an_open_or_inconsistent_mesh_is_refused(faces):
    from pfmocap.errors import InputError
    from pfmocap.likelihood.mesh import mesh_edges

    with pytest.raises(InputError, match="closed, consistently wound"):
        mesh_edges(np.array(faces))


def test_the_outline_winding_fills_the_triangles_turned_one_way():
    # two boxes overlapping in the picture (and in space): the winding number of the
    # outline is nonzero exactly on the pixels of the triangles facing the camera
    import trimesh
    from scipy.spatial.transform import Rotation

    from pfmocap.likelihood.mesh import _wind_outline, mesh_edges

    rng = np.random.default_rng(4)
    first, second = trimesh.creation.box((30, 18, 12)), trimesh.creation.icosphere(2, 11.0)
    for trial in range(5):
        turn = Rotation.random(random_state=trial)
        points = np.concatenate([turn.apply(first.vertices), second.vertices + [9.0, 4.0, 0.0]])
        faces = np.concatenate([first.faces, second.faces + len(first.vertices)])
        pixels = points[:, :2] + rng.uniform(20, 22, 2)  # seen along z
        edges, across = mesh_edges(faces)
        u0, v0, w, h = 3, 2, 60, 50
        winding = np.zeros((h, w + 1), dtype=np.int32)
        front = np.empty(len(faces), dtype=np.bool_)
        _wind_outline(winding, pixels[:, 0].copy(), pixels[:, 1].copy(), faces, edges, across,
                      front, u0, v0)
        a, b, c = (pixels[faces[:, k]] for k in range(3))
        facing = ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]) > 0
        np.testing.assert_array_equal(front, facing)
        expected = rasterise(pixels - [u0, v0], faces[facing], (w, h))
        np.testing.assert_array_equal(winding[:, :w] != 0, expected.astype(bool))
        assert expected.sum() > 500
