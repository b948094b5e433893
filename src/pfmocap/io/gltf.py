"""GLB of the tracked subject: its mesh skinned to the skeleton, with the motion as an
animation (glTF 2.0 through pygltflib), Y up as glTF wants.

The mesh is the body model's rest surface with its vertex normals (trimesh's, weighted
by the faces' angles; skinned with the vertices, so shading is smooth), one matte
material, and its four heaviest skin joints a vertex (renormalised); each joint is a
node whose rest frame is the world's, animated by its local rotation (quaternions) and,
for the root, its position.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pfmocap.files import atomic_output
from pfmocap.geometry.rotations import Z_UP_TO_Y_UP

SKIN_COLOUR = (0.80, 0.62, 0.52, 1.0)  # linear RGBA, a matte skin tone


def write_glb(path: str | os.PathLike, model, beta: np.ndarray, states: np.ndarray,
              fps: float) -> Path:
    """Write the animated, skinned subject as a binary glTF (.glb), atomically."""
    import pygltflib as gl

    M = Z_UP_TO_Y_UP
    skeleton = model.skeleton_for(beta)
    rest_joints = model.rest_joints(beta) @ M.T
    vertices = (model.rest_vertices(beta) @ M.T).astype(np.float32)
    faces = np.asarray(model.faces, dtype=np.uint32)
    normals = vertex_normals(vertices, faces)
    w4, j4 = _four_weights(model.skin_weights, model.skin_joints)
    states = np.atleast_2d(states)
    quaternions, root = _joint_motion(skeleton, states)
    times = (np.arange(len(states)) / fps).astype(np.float32)

    buffer = _Buffer()
    add = buffer.add
    position = add(vertices, gl.VEC3, gl.FLOAT, gl.ARRAY_BUFFER, bounds=True)
    normal = add(normals, gl.VEC3, gl.FLOAT, gl.ARRAY_BUFFER)
    joint_ids = add(j4, gl.VEC4, gl.UNSIGNED_SHORT, gl.ARRAY_BUFFER)
    weight_ids = add(w4, gl.VEC4, gl.FLOAT, gl.ARRAY_BUFFER)
    indices = add(faces.reshape(-1), gl.SCALAR, gl.UNSIGNED_INT, gl.ELEMENT_ARRAY_BUFFER)
    inverse_bind = np.tile(np.eye(4, dtype=np.float32), (skeleton.n_joints, 1, 1))
    inverse_bind[:, :3, 3] = -rest_joints
    inverse_binds = add(np.transpose(inverse_bind, (0, 2, 1)).reshape(-1, 16), gl.MAT4,
                        gl.FLOAT)  # column-major
    time_ids = add(times, gl.SCALAR, gl.FLOAT, bounds=True)

    parents = skeleton.parents
    nodes = []
    for j in range(skeleton.n_joints):
        offset = rest_joints[j] - (rest_joints[parents[j]] if parents[j] >= 0 else 0.0)
        nodes.append(gl.Node(name=skeleton.joint_names[j], translation=offset.tolist(),
                             children=[int(c) for c in np.flatnonzero(parents == j)]))
    mesh_node = len(nodes)
    nodes.append(gl.Node(name="body", mesh=0, skin=0))
    samplers, channels = [], []
    for j in range(skeleton.n_joints):
        samplers.append(gl.AnimationSampler(input=time_ids, output=add(
            quaternions[:, j], gl.VEC4, gl.FLOAT), interpolation="LINEAR"))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                            target=gl.AnimationChannelTarget(node=j,
                                                                             path="rotation")))
    samplers.append(gl.AnimationSampler(input=time_ids, output=add(root, gl.VEC3, gl.FLOAT),
                                        interpolation="LINEAR"))
    channels.append(gl.AnimationChannel(sampler=len(samplers) - 1,
                                        target=gl.AnimationChannelTarget(node=0,
                                                                         path="translation")))
    document = gl.GLTF2(
        scene=0, scenes=[gl.Scene(nodes=[0, mesh_node])], nodes=nodes,
        meshes=[gl.Mesh(primitives=[gl.Primitive(
            attributes=gl.Attributes(POSITION=position, NORMAL=normal, JOINTS_0=joint_ids,
                                     WEIGHTS_0=weight_ids), indices=indices, material=0)])],
        materials=[gl.Material(name="skin", doubleSided=False,
                               pbrMetallicRoughness=gl.PbrMetallicRoughness(
                                   baseColorFactor=list(SKIN_COLOUR), metallicFactor=0.0,
                                   roughnessFactor=0.8))],
        skins=[gl.Skin(joints=list(range(skeleton.n_joints)), inverseBindMatrices=inverse_binds,
                       skeleton=0)],
        animations=[gl.Animation(name="motion", samplers=samplers, channels=channels)],
        accessors=buffer.accessors, bufferViews=buffer.views,
        buffers=[gl.Buffer(byteLength=len(buffer.blob))])
    document.set_binary_blob(bytes(buffer.blob))
    path = Path(path)
    with atomic_output(path) as temporary:
        document.save_binary(str(temporary))
    return path


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit vertex normals (V, 3) float32: the faces' normals weighted by their angles at
    the vertex (trimesh); a vertex on no face gets +y."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    normals = np.array(mesh.vertex_normals, dtype=np.float64)
    length = np.linalg.norm(normals, axis=1)
    normals[length < 0.5] = (0.0, 1.0, 0.0)
    return (normals / np.linalg.norm(normals, axis=1, keepdims=True)).astype(np.float32)


def _four_weights(weights: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's four heaviest skin weights, renormalised (float32), and their joints
    (uint16; 0 where the weight is 0), as glTF's WEIGHTS_0 and JOINTS_0."""
    order = np.argsort(-weights, axis=1)[:, :4]
    w4 = np.take_along_axis(weights, order, axis=1)
    j4 = np.take_along_axis(joints, order, axis=1).astype(np.uint16)
    w4 = (w4 / w4.sum(axis=1, keepdims=True)).astype(np.float32)
    j4[w4 == 0] = 0
    return w4, j4


def _joint_motion(skeleton, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per frame, every joint's local rotation as a glTF quaternion (x, y, z, w), y up
    (T, J, 4), and the root's position (T, 3), float32."""
    M = Z_UP_TO_Y_UP
    local = skeleton.local_rotations(states)
    in_gltf = np.einsum("ab,tjbc,dc->tjad", M, local, M)
    quaternions = Rotation.from_matrix(in_gltf.reshape(-1, 3, 3)).as_quat().reshape(
        len(states), skeleton.n_joints, 4).astype(np.float32)
    root = (skeleton.joint_positions(states)[:, 0] @ M.T).astype(np.float32)
    return quaternions, root


class _Buffer:
    """The .glb's one binary buffer, with its buffer views and accessors."""

    def __init__(self) -> None:
        self.blob = bytearray()
        self.views: list = []
        self.accessors: list = []

    def add(self, array: np.ndarray, kind: str, component: int, target: int | None = None,
            bounds: bool = False) -> int:
        """``array`` appended (4-byte aligned) as a view and its accessor; the accessor's
        index (with its min and max where ``bounds``)."""
        import pygltflib as gl

        while len(self.blob) % 4:
            self.blob.append(0)
        data = np.ascontiguousarray(array).tobytes()
        self.views.append(gl.BufferView(buffer=0, byteOffset=len(self.blob),
                                        byteLength=len(data), target=target))
        self.blob.extend(data)
        accessor = gl.Accessor(bufferView=len(self.views) - 1, componentType=component,
                               count=len(array), type=kind)
        if bounds:
            accessor.min = np.asarray(array).min(axis=0).tolist() if kind != "SCALAR" else \
                [float(np.min(array))]
            accessor.max = np.asarray(array).max(axis=0).tolist() if kind != "SCALAR" else \
                [float(np.max(array))]
        self.accessors.append(accessor)
        return len(self.accessors) - 1
