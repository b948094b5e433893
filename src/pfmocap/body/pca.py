"""The data-driven body model: a linear shape space learnt from a population (anny), skinned.

Rest surface v(β) = v̄ + Σₖ βₖ Vₖ and joints j(β) = j̄ + Σₖ βₖ Jₖ, with β in
population standard deviations (prior N(0, I)), built by
``tools/build_body_model.py`` from anny 0.6.2 (code Apache-2.0, NAVER LABS;
body data CC0, MakeHuman) in pfmocap's T-pose. The surface follows the
standard skeleton by linear blend skinning (4 joints per vertex):
v' = Σ wᵢ (Gᵢ(x) G⁰ᵢ⁻¹) v, with G⁰ᵢ the joint's rest transform.
"""

from __future__ import annotations

from functools import cached_property
from importlib import resources

import numpy as np
from scipy.spatial import ConvexHull

from pfmocap.body._kinematics_kernel import forward_kinematics_kernel
from pfmocap.body.model import BodyModel, GaussianShapePrior, SurfaceProxy
from pfmocap.body.needle import NeedleBodyModel, fit_needles
from pfmocap.body.rings import rings_from_needles
from pfmocap.body.skeleton import Skeleton
from pfmocap.body.skeletons import standard
from pfmocap.body.skinning import (
    as_homogeneous,
    joint_motions,
    motions_from_rest,
    skin_kernel,
    skin_numpy,
    skin_shapes_kernel,
)
from pfmocap.errors import InputError

DATA_FILE = "pca_body.npz"


def load_pca_data() -> dict[str, np.ndarray]:
    """The shipped arrays, loaded with numpy alone."""
    with resources.files("pfmocap.body").joinpath("data", DATA_FILE).open("rb") as stream:
        with np.load(stream) as data:
            return {name: data[name] for name in data.files}


class PcaBodyModel(BodyModel):
    """The default body model: anny's population in a PCA shape space on the standard skeleton."""

    name = "pca"

    def __init__(self, parameterisation: str = "expmap") -> None:
        data = load_pca_data()
        self.mean_vertices = data["mean_vertices"].astype(np.float64)
        self.components = data["components"].astype(np.float64)
        self.joint_mean = data["joint_mean"].astype(np.float64)
        self.joint_components = data["joint_components"].astype(np.float64)
        self._faces = data["faces"].astype(np.int64)
        self.skin_weights = data["skin_weights"].astype(np.float64)
        self.skin_joints = data["skin_joints"].astype(np.int64)
        self.offset_slots = data["offset_slots"].astype(np.int64)
        self.offset_mean = data["offset_mean"].astype(np.float64)
        self.offset_components = data["offset_components"].astype(np.float64)
        self._last_points: tuple[bytes, np.ndarray] | None = None
        self._last_rings: tuple | None = None
        self.proxy_vertices = data["proxy_vertices"].astype(np.int64)
        self.proxy_faces = data["proxy_faces"].astype(np.int64)
        self.template = standard(parameterisation)
        if list(data["joint_names"]) != self.template.joint_names:
            raise InputError(f"{DATA_FILE} was built for other joints: {list(data['joint_names'])}")
        k = self.components.shape[0]
        self.shape_prior = GaussianShapePrior(np.zeros(k), np.ones(k))
        self.skeleton = self.skeleton_for(np.zeros(k))

    @property
    def n_shape(self) -> int:
        return self.components.shape[0]

    @property
    def faces(self) -> np.ndarray:
        return self._faces

    def rest_vertices(self, beta: np.ndarray) -> np.ndarray:
        """The unposed surface (V, 3) of shape β, in the T-pose."""
        beta = self.check_shape(beta)
        return self.mean_vertices + np.tensordot(beta, self.components, axes=1)

    def skin_points(self, beta: np.ndarray) -> np.ndarray:
        """Each vertex's rest point for each of its skin joints (V, S, 3).

        They differ from the rest vertex only where several joints blend: there anny's
        T-posing moved the vertex differently for each (see tools/build_body_model.py),
        and skinning each joint's own point reproduces anny's posing exactly.
        """
        beta = self.check_shape(beta)
        key = beta.tobytes()
        if self._last_points is not None and self._last_points[0] == key:
            return self._last_points[1]
        n_vertices, n_slots = self.skin_weights.shape
        points = np.repeat(self.rest_vertices(beta)[:, None, :], n_slots, axis=1)
        flat = points.reshape(-1, 3)
        flat[self.offset_slots] += self.offset_mean + np.tensordot(beta, self.offset_components,
                                                                   axes=1)
        points.flags.writeable = False
        self._last_points = (key, points)  # tracking poses one shape many times
        return points

    def rest_joints(self, beta: np.ndarray) -> np.ndarray:
        beta = self.check_shape(beta)
        return self.joint_mean + np.tensordot(beta, self.joint_components, axes=1)

    def skeleton_for(self, beta: np.ndarray) -> Skeleton:
        return self.template.with_offsets(self._bone_offsets(self.rest_joints(beta)))

    def _bone_offsets(self, joints: np.ndarray) -> np.ndarray:
        """Each joint's rest offset from its parent, of rest joints (…, J, 3)."""
        parents = self.template.parents
        return joints - np.where(parents[:, None] >= 0, joints[..., np.maximum(parents, 0), :],
                                 0.0)

    def _skinning(self, beta: np.ndarray,
                  states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Skin points (V, S, 3) and each joint's rotation (N, J, 3, 3) and translation."""
        rotation, translation = joint_motions(self.skeleton_for(beta), self.rest_joints(beta),
                                              states)
        return self.skin_points(beta), rotation, translation

    def skinning_transforms(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Each joint's rigid motion from the rest (T-)pose, G G⁰⁻¹, as (N, J, 4, 4)."""
        _, rotation, translation = self._skinning(beta, states)
        return as_homogeneous(rotation, translation)

    def vertices(self, beta: np.ndarray, states: np.ndarray,
                 offsets: np.ndarray | None = None) -> np.ndarray:
        """Posed surface (N, V, 3); ``offsets`` (V, 3), if given, displace the rest surface
        before skinning (clothing, say) and move with it."""
        points, weights, joints, rotation, translation = self._skinning_inputs(beta, states)
        if offsets is not None:
            offsets = np.asarray(offsets, dtype=np.float64)
            if offsets.shape != (points.shape[0], 3):
                raise InputError(f"offsets must be ({points.shape[0]}, 3), got {offsets.shape}")
            points = np.ascontiguousarray(points + offsets[:, None, :])
        return skin_kernel(points, weights, joints, rotation, translation)

    def vertices_of_shapes(self, betas: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Posed surfaces (N, V, 3), each of its own shape βₙ in state xₙ: the rest
        surfaces' blend of the shape components done for all at once (one pass over
        the components rather than one a shape)."""
        return self.pose_blends(self.blend_shapes(betas), states)

    def blend_shapes(self, betas: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rest surfaces (N, V, 3), skin slots' offsets (N, M, 3) and joints (N, J, 3)
        of shapes ``betas`` (N, B), for :meth:`pose_blends` (which may take a slice of
        each, in threads: this uses the BLAS's)."""
        betas = np.atleast_2d(np.asarray(betas, dtype=np.float64))
        if betas.ndim != 2 or betas.shape[1] != self.n_shape:
            raise InputError(f"betas must be (N, {self.n_shape}), got {betas.shape}")
        n = len(betas)
        # the means added in place: a second array of N surfaces would cost more in page
        # faults (3.4 ms for 16) than the product itself (1.3 ms)
        rest = betas @ self.components.reshape(self.n_shape, -1)
        rest += self.mean_vertices.reshape(-1)
        slot_offsets = betas @ self.offset_components.reshape(self.n_shape, -1)
        slot_offsets += self.offset_mean.reshape(-1)
        joints = self.joint_mean + (betas @ self.joint_components.reshape(self.n_shape, -1)
                                    ).reshape(n, -1, 3)
        return rest.reshape(n, -1, 3), slot_offsets.reshape(n, -1, 3), joints

    def pose_blends(self, blends: tuple[np.ndarray, np.ndarray, np.ndarray],
                    states: np.ndarray) -> np.ndarray:
        """Posed surfaces (N, V, 3) of shapes blended by :meth:`blend_shapes`, each in
        its state xₙ (N, D)."""
        rest, slot_offsets, joints = blends
        states = np.atleast_2d(np.asarray(states, dtype=np.float64))
        if len(states) != len(rest):
            raise InputError(f"states must be ({len(rest)}, D) beside the shapes, got "
                             f"{states.shape}")
        template, offsets = self.template, self._bone_offsets(joints)
        states = template.checked_states(states)
        transforms = np.empty((len(rest), template.n_joints, 4, 4))
        for k in range(len(rest)):  # each shape's own bones
            forward_kinematics_kernel(states[k:k + 1], *template.kernel_tables_with(offsets[k]),
                                      transforms[k:k + 1])
        return skin_shapes_kernel(rest, slot_offsets, self._offset_of, self.skin_weights,
                                  self.skin_joints, *motions_from_rest(transforms, joints))

    @cached_property
    def _offset_of(self) -> np.ndarray:
        """Each (vertex, skin slot)'s row of the blend offsets (V, S), −1 where none."""
        out = np.full(self.skin_weights.size, -1, dtype=np.int64)
        out[self.offset_slots] = np.arange(len(self.offset_slots))
        return out.reshape(self.skin_weights.shape)

    def vertices_numpy(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The readable reference of :meth:`vertices`."""
        return skin_numpy(*self._skinning_inputs(beta, states))

    def _skinning_inputs(self, beta, states, subset=slice(None)):
        points, rotation, translation = self._skinning(beta, states)
        return (np.ascontiguousarray(points[subset]), self.skin_weights[subset],
                self.skin_joints[subset], rotation, translation)

    def ring_chain(self, beta: np.ndarray, stations: int = 5, directions: int = 8):
        """Convex rings of the shape's surface (needles cast against it at ``stations``
        stations a segment) for fast silhouettes; kept for the last shape."""
        beta = self.check_shape(beta)
        key = (beta.tobytes(), stations, directions)
        if self._last_rings is None or self._last_rings[0] != key:
            needles = fit_needles((self.rest_vertices(beta), self.faces), self.skeleton_for(beta),
                                  self.owners, stations=stations, directions=directions)
            self._last_rings = (key, rings_from_needles(needles, needles.default_shape()))
        return self._last_rings[1]

    def tracking_proxy(self) -> PcaTrackingProxy:
        """The mean mesh decimated to about 3000 triangles (built by the data builder) on a
        subset of the vertices, so it follows shape and skinning exactly."""
        return PcaTrackingProxy(self)


    @cached_property
    def owners(self) -> np.ndarray:
        """The joint with the largest skin weight of each vertex (V,)."""
        return self.skin_joints[np.arange(len(self.skin_joints)),
                                np.argmax(self.skin_weights, axis=1)]

    def _owned_by(self, *joints: str) -> np.ndarray:
        return np.isin(self.owners, [self.template.joint_index(n) for n in joints])

    @cached_property
    def _torso_vertices(self) -> np.ndarray:
        """Vertices owned mostly by the pelvis, spine or thorax (arms excluded)."""
        return self._owned_by("pelvis", "spine", "thorax")

    def measurements(self, beta: np.ndarray) -> dict[str, float]:
        v = self.rest_vertices(beta)
        j = self.rest_joints(beta)
        name = self.template.joint_index

        def girth(height: float, selection: np.ndarray, slab: float = 0.01) -> float:
            points = v[selection & (np.abs(v[:, 2] - height) < slab)][:, :2]
            return float(ConvexHull(points).area) if len(points) >= 3 else float("nan")

        def length(a: str, b: str) -> float:
            return float(0.5 * (np.linalg.norm(j[name("l_" + a)] - j[name("l_" + b)])
                                + np.linalg.norm(j[name("r_" + a)] - j[name("r_" + b)])))

        hip_z, knee_z = j[name("l_hip"), 2], j[name("l_knee"), 2]
        left_leg = self._owned_by("l_hip", "l_knee")
        return {
            "height": float(v[:, 2].max() - v[:, 2].min()),
            "thigh": length("hip", "knee"), "shin": length("knee", "ankle"),
            "upper_arm": length("shoulder", "elbow"), "forearm": length("elbow", "wrist"),
            "torso": float(np.linalg.norm(j[name("neck")] - j[name("pelvis")])),
            "chest_girth": girth(j[name("thorax"), 2], self._torso_vertices),
            "waist_girth": girth(j[name("spine"), 2], self._torso_vertices),
            "hip_girth": girth(hip_z, self._owned_by("pelvis", "spine", "l_hip", "r_hip")),
            "thigh_girth": girth(hip_z - 0.25 * (hip_z - knee_z), left_leg),
        }


class PcaTrackingProxy(SurfaceProxy):
    """A subset of the pca model's vertices with decimated faces."""

    def __init__(self, model: PcaBodyModel) -> None:
        self.model = model
        self.faces = model.proxy_faces
        self._weights = np.ascontiguousarray(model.skin_weights[model.proxy_vertices])
        self._joints = np.ascontiguousarray(model.skin_joints[model.proxy_vertices])

    def vertices(self, beta: np.ndarray, states: np.ndarray) -> np.ndarray:
        points, rotation, translation = self.model._skinning(beta, states)
        subset = np.ascontiguousarray(points[self.model.proxy_vertices])
        return skin_kernel(subset, self._weights, self._joints, rotation, translation)


def default_needle_model() -> NeedleBodyModel:
    """Needles fitted to the mean adult of the pca model (its own skin owners)."""
    pca = PcaBodyModel()
    beta = pca.default_shape()
    return fit_needles((pca.rest_vertices(beta), pca.faces), pca.skeleton_for(beta),
                       pca.owners)
