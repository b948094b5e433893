"""Ray casting against a sphere and a box, worked out by hand."""

import numpy as np
import trimesh

from pfmocap.geometry.raycast import first_hits


def test_rays_from_inside_a_sphere_hit_its_radius():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    rng = np.random.default_rng(0)
    directions = rng.normal(size=(300, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    hits = first_hits(np.zeros((300, 3)), directions, sphere.vertices, sphere.faces)
    assert np.all(hits <= 0.5 + 1e-9) and np.all(hits > 0.5 * 0.998)


def test_first_of_several_hits_and_misses():
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))  # faces at ±1
    origins = np.array([[-5.0, 0.2, 0.3], [-5.0, 3.0, 0.0], [0.0, 0.0, 0.0], [5.0, 0, 0]])
    directions = np.array([[2.0, 0, 0], [1.0, 0, 0], [0.0, 0, 1], [1.0, 0, 0]])
    hits = first_hits(origins, directions, box.vertices, box.faces)
    np.testing.assert_allclose(hits[:3], [2.0, np.inf, 1.0])  # t in units of the direction
    assert hits[3] == np.inf  # pointing away
    last = first_hits(origins, directions, box.vertices, box.faces, last=True)
    np.testing.assert_allclose(last[:3], [3.0, np.inf, 1.0])
