"""The shipped data-driven body model: loads with numpy alone, reproduces anny bodies, poses."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.body.skinning import skin_kernel
from pfmocap.errors import InputError

FIXTURE = Path(__file__).with_name("fixtures") / "anny_bodies.npz"
BUILDER = Path(__file__).resolve().parents[2] / "tools" / "build_body_model.py"


@pytest.fixture(scope="module")
def model():
    return load_body_model("pca")


def test_loads_with_numpy_alone_and_is_small():
    code = ("import sys, pfmocap.body as b; m = b.load_body_model(); "
            "print(m.n_shape, 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    n_shape, torch_loaded = out.stdout.split()
    assert 25 <= int(n_shape) <= 40 and torch_loaded == "False"
    from pfmocap.body import pca

    data_file = Path(pca.__file__).with_name("data") / pca.DATA_FILE
    assert data_file.stat().st_size < 10e6


def fitted_shape(model, vertices: np.ndarray) -> np.ndarray:
    """β of the shape space closest to a T-posed mesh (least squares over its vertices)."""
    basis = model.components.reshape(model.n_shape, -1)
    beta, *_ = np.linalg.lstsq(basis.T, (vertices - model.mean_vertices).reshape(-1), rcond=None)
    return beta


def assert_poses_like_anny(model, t_posed, states, anny_posed) -> None:
    """The shipped model, posed, against anny's own posed mesh of the same body and pose.

    Skinning anny's exact T-posed body with the shipped weights, joints and blend offsets
    agrees within 2 mm at every vertex; the whole model (shape space included) differs by
    no more than the shape space's own error at rest (held-out max 4.05 mm) plus 1 mm.
    """
    beta = fitted_shape(model, t_posed)
    rest = model.rest_vertices(beta)
    transforms = model.skinning_transforms(beta, states)
    exact_points = t_posed[:, None, :] + (model.skin_points(beta) - rest[:, None, :])
    skinned = skin_kernel(exact_points, model.skin_weights, model.skin_joints,
                          np.ascontiguousarray(transforms[..., :3, :3]),
                          np.ascontiguousarray(transforms[..., :3, 3]))
    rest_error = np.linalg.norm(rest - t_posed, axis=1).max()
    for ours_skinned, ours, theirs in zip(skinned, model.vertices(beta, states), anny_posed,
                                          strict=True):
        assert np.linalg.norm(ours_skinned - theirs, axis=1).max() < 0.002
        error = np.linalg.norm(ours - theirs, axis=1)
        assert error.mean() < 0.0005 and error.max() < rest_error + 0.001


def test_posing_reproduces_anny_own_posed_meshes(model):
    fixture = np.load(FIXTURE)
    for t_posed, posed in zip(fixture["vertices"], fixture["posed_vertices"], strict=True):
        assert_poses_like_anny(model, t_posed.astype(float), fixture["states"], posed)


def test_posing_against_anny_itself(model):
    """Runs only where anny (and torch) are installed: fresh bodies and poses."""
    pytest.importorskip("anny", reason="anny is not installed (pip install torch==2.13.0 "
                        "anny==0.6.2); tests/body/fixtures/anny_bodies.npz checks the same")
    import importlib.util

    import anny

    spec = importlib.util.spec_from_file_location("build_body_model", BUILDER)
    builder = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(builder)
    reference = anny.Anny()
    rng = np.random.default_rng(123)
    phenotypes = builder.sample_phenotypes(rng, 2)
    t_posed, _ = builder.t_posed_bodies(reference, phenotypes)
    states = builder.fixture_states(model.skeleton.layout, rng)
    for b in range(2):
        one = {k: np.repeat(v[b:b + 1], len(states)) for k, v in phenotypes.items()}
        skinning = model.skinning_transforms(fitted_shape(model, t_posed[b]), states)
        posed = builder.posed_like_pfmocap(reference, one, skinning)
        assert_poses_like_anny(model, t_posed[b], states, posed)


def test_held_out_anny_bodies_are_reproduced_within_5_mm(model):
    fixture = np.load(FIXTURE)
    for vertices, joints in zip(fixture["vertices"], fixture["joints"], strict=True):
        beta = fitted_shape(model, vertices)
        error = np.linalg.norm(model.rest_vertices(beta) - vertices, axis=1)
        assert error.max() < 0.005, error.max()
        assert np.linalg.norm(model.rest_joints(beta) - joints, axis=1).max() < 0.005


def test_default_adults_and_the_first_component(model):
    beta = model.default_shape()
    assert np.array_equal(beta, np.zeros(model.n_shape))
    height = model.measurements(beta)["height"]
    assert 1.55 < height < 1.95
    for sign in (-2.0, 2.0):
        shifted = beta.copy()
        shifted[0] = sign
        assert abs(model.measurements(shifted)["height"] - height) > 0.05
    samples = model.shape_prior.sample(np.random.default_rng(0), 20)
    heights = [model.measurements(b)["height"] for b in samples]
    assert 1.3 < min(heights) and max(heights) < 2.2  # a standard normal over the population


def test_joints_move_with_the_shape(model):
    beta = np.zeros(model.n_shape)
    beta[0] = 2.0
    taller = model.skeleton_for(beta)
    assert not np.allclose(taller.offsets, model.skeleton.offsets)
    state = np.zeros((1, model.skeleton.layout.size))
    np.testing.assert_allclose(model.joints(beta, state)[0], model.rest_joints(beta), atol=1e-12)


def test_rest_state_gives_the_rest_surface_and_an_elbow_moves_only_the_arm(model):
    beta = model.default_shape()
    state = np.zeros((1, model.skeleton.layout.size))
    rest = model.vertices(beta, state)[0]
    np.testing.assert_allclose(rest, model.rest_vertices(beta), atol=1e-6)
    state[0, model.skeleton.layout.index("l_elbow.flex")] = 1.2
    moved = np.linalg.norm(model.vertices(beta, state)[0] - rest, axis=1) > 1e-6
    assert moved.sum() > 500
    assert (rest[moved, 0] > 0.25).all()  # only left-arm vertices (the arm lies along +x)
    legs = rest[:, 2] < model.rest_joints(beta)[model.skeleton.joint_index("l_hip"), 2] - 0.1
    assert not moved[legs].any()


def test_measurements_are_human(model):
    m = model.measurements(model.default_shape())
    assert 0.7 < m["chest_girth"] < 1.3 and 0.6 < m["waist_girth"] < 1.2
    assert 0.35 < m["thigh_girth"] < 0.8 and 0.3 < m["thigh"] < 0.5


def test_exported_mesh_reloads(model, tmp_path):
    trimesh = pytest.importorskip("trimesh")
    beta = model.default_shape()
    state = np.zeros(model.skeleton.layout.size)
    path = model.export_mesh(beta, state, tmp_path / "body.ply")
    loaded = trimesh.load(path, process=False)
    np.testing.assert_allclose(np.asarray(loaded.vertices), model.vertices(beta, state[None])[0],
                               atol=1e-5)


def test_compiled_skinning_agrees_with_the_numpy_reference(model):
    rng = np.random.default_rng(4)
    beta = rng.normal(size=model.n_shape)
    states = rng.normal(0.0, 0.3, (3, model.skeleton.layout.size))
    np.testing.assert_allclose(model.vertices(beta, states), model.vertices_numpy(beta, states),
                               atol=1e-12)


def test_surfaces_of_many_shapes_at_once_are_each_shape_posed_alone(model):
    """The batched blend (one pass over the components for all shapes) against posing each
    shape alone with the readable skinning reference."""
    rng = np.random.default_rng(3)
    skeleton = model.skeleton
    betas = rng.normal(0.0, 1.0, (5, model.n_shape))
    states = np.clip(rng.normal(0.0, 0.3, (5, skeleton.layout.size)), skeleton.layout.lower,
                     skeleton.layout.upper)
    together = model.vertices_of_shapes(betas, states)
    alone = np.stack([model.vertices_numpy(beta, state[None])[0]
                      for beta, state in zip(betas, states, strict=True)])
    assert together.shape == (5, model.mean_vertices.shape[0], 3)
    np.testing.assert_allclose(together, alone, atol=1e-12)
    with pytest.raises(InputError, match="betas must be"):
        model.vertices_of_shapes(betas[:, :3], states)
    with pytest.raises(InputError, match="states must be"):
        model.vertices_of_shapes(betas, states[:3])
    # blended once, posed a block at a time (as the mesh likelihood's threads do)
    blends = model.blend_shapes(betas)
    blocks = [model.pose_blends([part[k:k + 2] for part in blends], states[k:k + 2])
              for k in (0, 2, 4)]
    np.testing.assert_array_equal(np.concatenate(blocks), together)
