"""The animated GLB: reloads in trimesh, and skinning its own nodes reproduces the pose."""

import numpy as np
import pygltflib
import trimesh
from scipy.spatial.transform import Rotation

from pfmocap.body import load_body_model
from pfmocap.geometry.rotations import Z_UP_TO_Y_UP
from pfmocap.io.gltf import write_glb


def accessor(document, blob, index):
    a = document.accessors[index]
    view = document.bufferViews[a.bufferView]
    dtype = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_SHORT: np.uint16,
             pygltflib.UNSIGNED_INT: np.uint32}[a.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[a.type]
    data = np.frombuffer(blob, dtype, a.count * width, view.byteOffset)
    return data.reshape(a.count, width) if width > 1 else data


def test_glb_reloads_and_its_skinning_gives_the_pose(tmp_path):
    model = load_body_model("pca")
    beta = model.default_shape()
    layout = model.skeleton.layout
    states = np.zeros((3, layout.size))
    states[:, :3] = [0.2, -0.1, 0.0]
    states[1, layout.index("l_elbow.flex")] = 1.0
    states[2, layout.index("r_knee.flex")] = 0.8
    states[2, 5] = 0.5  # turned about the vertical
    path = write_glb(tmp_path / "motion.glb", model, beta, states, fps=30.0)
    scene = trimesh.load(path)
    mesh = list(scene.geometry.values())[0]
    assert len(mesh.vertices) == len(model.rest_vertices(beta)) and len(mesh.faces) == len(
        model.faces)

    document = pygltflib.GLTF2().load_binary(str(path))
    blob = document.binary_blob()
    primitive = document.meshes[0].primitives[0]
    rest = accessor(document, blob, primitive.attributes.POSITION).astype(float)
    joints = accessor(document, blob, primitive.attributes.JOINTS_0).astype(int)
    weights = accessor(document, blob, primitive.attributes.WEIGHTS_0).astype(float)
    inverse_bind = accessor(document, blob, document.skins[0].inverseBindMatrices).reshape(
        -1, 4, 4).transpose(0, 2, 1)
    animation = document.animations[0]
    tracks = {}
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        tracks[(channel.target.node, channel.target.path)] = accessor(document, blob,
                                                                      sampler.output)
    parents = model.skeleton.parents
    M = Z_UP_TO_Y_UP
    for t in range(3):  # evaluate the glTF skin by hand, frame by frame
        world = np.zeros((len(parents), 4, 4))
        for j, node in enumerate(document.nodes[:len(parents)]):
            local = np.eye(4)
            local[:3, :3] = Rotation.from_quat(tracks[(j, "rotation")][t]).as_matrix()
            local[:3, 3] = tracks[(0, "translation")][t] if j == 0 else node.translation
            world[j] = local if parents[j] < 0 else world[parents[j]] @ local
        skinning = world @ inverse_bind
        homogeneous = np.hstack([rest, np.ones((len(rest), 1))])
        posed = np.einsum("vk,vkab,vb->va", weights, skinning[joints], homogeneous)[:, :3]
        ours = model.vertices(beta, states[t:t + 1])[0] @ M.T
        error = np.linalg.norm(posed - ours, axis=1)
        assert error.mean() < 0.003 and np.percentile(error, 99) < 0.02, (t, error.mean())


def test_glb_has_outward_unit_normals_and_a_material(tmp_path):
    model = load_body_model("pca")
    beta = model.default_shape()
    states = np.zeros((1, model.skeleton.layout.size))
    document = pygltflib.GLTF2().load_binary(str(write_glb(tmp_path / "m.glb", model, beta,
                                                           states, fps=30.0)))
    blob = document.binary_blob()
    primitive = document.meshes[0].primitives[0]
    normals = accessor(document, blob, primitive.attributes.NORMAL).astype(float)
    rest = accessor(document, blob, primitive.attributes.POSITION).astype(float)
    faces = accessor(document, blob, primitive.indices).reshape(-1, 3).astype(int)
    a, b, c = rest[faces[:, 0]], rest[faces[:, 1]], rest[faces[:, 2]]
    unit = np.cross(b - a, c - a)
    unit /= np.linalg.norm(unit, axis=1, keepdims=True)
    by_hand = np.zeros_like(rest)
    corners = (a, b, c)
    for k in range(3):  # each face's unit normal weighted by its angle at the vertex
        u, w = corners[(k + 1) % 3] - corners[k], corners[(k + 2) % 3] - corners[k]
        cosine = np.einsum("fa,fa->f", u, w) / np.linalg.norm(u, axis=1) / np.linalg.norm(
            w, axis=1)
        np.add.at(by_hand, faces[:, k], unit * np.arccos(np.clip(cosine, -1, 1))[:, None])
    by_hand /= np.linalg.norm(by_hand, axis=1, keepdims=True)
    np.testing.assert_allclose(normals, by_hand, atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    volume = np.einsum("fa,fa->f", a, np.cross(b, c)).sum() / 6.0  # > 0: faces wound outward
    assert 0.03 < volume < 0.2, volume  # m³, a person's
    material = document.materials[primitive.material]
    assert material.pbrMetallicRoughness.metallicFactor == 0.0
