"""bodytrack's primitive body: geometry, posing, export, and overlap with the real silhouettes."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from pfmocap.body.primitive import PrimitiveBodyModel
from pfmocap.body.skeletons import from_bodytrack_pose
from pfmocap.errors import InputError
from pfmocap.io.bodytrack import read_pose_values


@pytest.fixture(scope="module")
def model(shared_data):
    return load_body_model("bodytrack",
                           shared_data / "bodytrack" / "sequenceB_1" / "BodyShapeParameters.txt")


@pytest.fixture(scope="module")
def initial_state(shared_data):
    return from_bodytrack_pose(read_pose_values(shared_data / "bodytrack" / "sequenceB_1" /
                                          "InitialPose.txt"))


def test_shape_vector_and_mesh(model):
    beta = model.default_shape()
    assert model.n_shape == 58 and beta.shape == (58,)
    assert beta[0] == pytest.approx(0.16) and beta[40] == pytest.approx(0.578571268037074)
    vertices = model.vertices(beta, np.zeros((3, 31)))
    assert vertices.shape == (3, 340, 3) and model.faces.shape == (640, 3)
    assert model.faces.max() < 340
    with pytest.raises(InputError, match=r"shape \(58,\)"):
        model.vertices(beta[:10], np.zeros((1, 31)))


def test_surfaces_of_several_shapes_are_each_shape_posed_alone(model, initial_state):
    betas = np.stack([model.default_shape(), model.default_shape()])
    betas[1, 0] += 0.02
    states = np.concatenate([np.atleast_2d(initial_state), np.zeros((1, 31))])
    together = model.vertices_of_shapes(betas, states)
    for k in range(2):
        np.testing.assert_array_equal(together[k], model.vertices(betas[k], states[k:k + 1])[0])
    assert not np.allclose(together[0], together[1])
    blends = model.blend_shapes(betas)  # the generic blend: the shapes, a row each
    np.testing.assert_array_equal(model.pose_blends([p[1:] for p in blends], states[1:]),
                                  together[1:])


def test_surface_is_closed_and_faces_outwards(model, initial_state):
    trimesh = pytest.importorskip("trimesh")
    for state in (np.zeros(31), initial_state[0]):
        mesh = trimesh.Trimesh(model.vertices(model.default_shape(), state[None])[0],
                               model.faces, process=False)
        assert mesh.is_watertight and mesh.is_winding_consistent
        assert mesh.volume > 0.05  # outward normals give a positive volume (m³)


def test_cylinders_follow_the_file(model):
    local = model.local_vertices(model.default_shape())
    torso_bottom = local[:16]
    # torso: bottom radius 160 mm, x-scale 0.8838, y-scale 1
    np.testing.assert_allclose(torso_bottom[:, 0].max(), 0.16 * 0.883801457794)
    np.testing.assert_allclose(torso_bottom[:, 1].max(), 0.16 * np.sin(4 * 2 * np.pi / 16))
    np.testing.assert_allclose(local[16:32, 2], 0.578571268037074)


def test_bending_an_elbow_moves_the_forearm_only(model, initial_state):
    beta = model.default_shape()
    bent = initial_state.copy()
    bent[0, model.skeleton.layout.index("l_elbow.flex")] += 0.5
    moved = np.linalg.norm(model.vertices(beta, bent)[0] - model.vertices(beta, initial_state)[0],
                           axis=1) > 1e-9
    names = np.array([model.skeleton.joint_names[j] for j in model.vertex_joint])
    forearm = np.flatnonzero(names == "l_elbow")
    far_end = np.r_[forearm[16:32], forearm[33]]  # the wrist ring and cap (elbow ring pivots)
    assert moved[far_end].all()
    assert not moved[names != "l_elbow"].any()


def test_measurements_are_of_an_adult(model):
    m = model.measurements(model.default_shape())
    assert 1.55 < m["height"] < 1.95
    assert m["thigh"] == pytest.approx(0.5 * (0.424775528050607 + 0.393591975105289))
    assert 0.5 < m["chest_girth"] < 1.4


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".glb"])
def test_exported_meshes_reload_with_the_same_vertices(model, initial_state, tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    beta = model.default_shape()
    path = model.export_mesh(beta, initial_state[0], tmp_path / f"body{suffix}")
    loaded = trimesh.load(path, force="mesh", process=False)
    np.testing.assert_allclose(np.asarray(loaded.vertices),
                               model.vertices(beta, initial_state)[0], atol=1e-5)
    assert len(loaded.faces) == len(model.faces)
    assert not list(tmp_path.glob(".body*"))
    with pytest.raises(InputError, match="mesh format"):
        model.export_mesh(beta, initial_state[0], tmp_path / "body.stl")


def test_shape_prior_centres_on_the_file(model):
    prior = model.shape_prior
    samples = prior.sample(np.random.default_rng(0), 2000)
    np.testing.assert_allclose(samples.mean(axis=0), model.default_shape(),
                               atol=5 * prior.sd.max() / np.sqrt(2000))
    assert prior.log_density(model.default_shape()) > prior.log_density(samples[0])


def _silhouette_iou(shared_data, model, state):
    cv2 = pytest.importorskip("cv2")
    folder = shared_data / "bodytrack" / "sequenceB_1"
    points = model.vertices(model.default_shape(), state)[0] * 1000.0
    ious = []
    for camera in range(1, 5):
        v = np.loadtxt(folder / "CALIB" / f"Camera{camera}.cal")
        K = np.array([[v[0], v[4] * v[0], v[2]], [0, v[1], v[3]], [0, 0, 1]])
        rvec, _ = cv2.Rodrigues(v[10:19].reshape(3, 3))
        uv, _ = cv2.projectPoints(points.reshape(-1, 1, 3), rvec, v[19:22], K, v[5:10])
        uv = np.round(uv.reshape(-1, 2)).astype(np.int32)
        mask = cv2.imread(str(folder / f"FG{camera}" / "image0000.bmp"), cv2.IMREAD_GRAYSCALE) > 0
        drawn = np.zeros(mask.shape, np.uint8)
        for face in model.faces:
            cv2.fillConvexPoly(drawn, uv[face], 255)
        body = drawn > 0
        ious.append((body & mask).sum() / (body | mask).sum())
    return np.array(ious)


def test_the_initial_pose_covers_the_real_silhouettes(shared_data, model, initial_state):
    ious = _silhouette_iou(shared_data, model, initial_state)
    assert (ious > 0.55).all(), ious  # measured 0.64–0.73 (masks include shadows and feet)
    stiff = initial_state.copy()
    stiff[0, 6:] = 0.0
    assert _silhouette_iou(shared_data, model, stiff).mean() < ious.mean() - 0.1


def test_unknown_models_and_missing_paths_are_clear_errors():
    with pytest.raises(InputError, match="needs path="):
        load_body_model("bodytrack")
    with pytest.raises(InputError, match="unknown body model 'smpl'"):
        load_body_model("smpl")
    with pytest.raises(InputError):
        PrimitiveBodyModel(np.zeros(10))
