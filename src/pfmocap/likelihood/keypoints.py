"""A robust reprojection term of 2D body keypoints, added to an image likelihood.

For each camera c and keypoint k seen with visibility v_ck ≥ ``min_visibility``
(:mod:`pfmocap.vision.keypoints`), the point where the detector puts the landmark of the
joint it stands for — the joint moved by its learnt offset in its parent's frame
(:func:`pfmocap.vision.keypoints.landmark_positions`: the ankles' ~5 cm up the shin), or
the joint itself with ``landmark_offsets`` off — is projected and its distance from the
detection, in pixels, is brought to metres at its depth (× z / f), so one σ means the same
on any camera and resolution:

    log p(keypoints | x) = − weight Σ_c Σ_k v_ck log(1 + (e_ck / σ_k)²)

a Cauchy (Lorentzian) loss: a detection far off — a swapped limb, another person —
costs at most a few units, where a squared loss would let it pull the whole body. σ is
larger at the hips, whose landmarks sit above and outside the joint centres. The heels'
and toe tips' landmarks (``feet``, off by default: they did not pay) ride on the toe
joints at learnt offsets in the foot's frame, to hold the foot's pitch and turn. On a
synthetic session (raised hands, humaneva4) the detector's landmarks lay 25–60 mm
(median) from the true joints at their depth (design notes).

Frames without keypoints add nothing, so the term can always be on.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numba
import numpy as np

from pfmocap.errors import InputError
from pfmocap.geometry.camera import CameraRig, camera_scalars, pixel_of
from pfmocap.vision.keypoints import landmark_layout, landmark_positions, landmark_sites

BEHIND_LOSS = float(np.log1p(100.0))  # a joint at or behind a camera: as if 10 σ off


@dataclass(frozen=True)
class KeypointSettings:
    """The keypoint term's weight, its Cauchy scale σ at a joint's depth (larger at the
    hips), the detections it trusts, and where it compares them."""

    weight: float = 1.0  # of the whole term, against the image likelihood's
    sigma: float = 0.05  # m, at the joint's depth
    hip_sigma: float = 0.08  # m: the hips' landmarks sit above and outside the joints
    min_visibility: float = 0.5  # detections less visible than this are left out
    #: compare the detections with where the detector puts a joint's landmark, not the joint
    landmark_offsets: bool = True
    #: the heels' and toe tips' landmarks too (:data:`pfmocap.vision.keypoints.FOOT_SITES`;
    #: only with ``landmark_offsets``: they are offsets from the toe joints)
    feet: bool = False


class KeypointTerm:
    """The keypoints' log-likelihood (see the module's docstring) of a skeleton's states."""

    def __init__(self, skeleton, cameras, settings: KeypointSettings = KeypointSettings()
                 ) -> None:
        names = skeleton.joint_names
        used = [(site, names.index(joint), k)
                for site, (joint, k) in landmark_sites(
                    settings.feet and settings.landmark_offsets).items() if joint in names]
        self.skeleton, self.cameras, self.settings = skeleton, cameras, settings
        self.names = [site for site, _, _ in used]  # the joints' and the feet's landmarks
        self._layout = landmark_layout(skeleton, self.names)
        self.joints = np.array([i for _, i, _ in used], dtype=np.int64)
        self.landmarks = np.array([k for _, _, k in used], dtype=np.int64)
        self.sigma = np.array([settings.hip_sigma if j.endswith("_hip") else settings.sigma
                               for j, _, _ in used])
        self._Ks, self._dists, self._Rs, self._ts, _ = CameraRig(cameras).arrays()

    def points(self, states: np.ndarray | None, joints: np.ndarray | None = None,
               transforms: np.ndarray | None = None) -> np.ndarray:
        """The points (N, K, 3) compared with the keypoints: the landmarks' (or the joints',
        ``landmark_offsets`` off), from the states' kinematics where given (then
        ``states`` may be None)."""
        if not self.settings.landmark_offsets:
            if joints is None:
                joints = self.skeleton.joint_positions(states)
            return joints[:, self.joints]
        if transforms is None or joints is None:
            transforms, joints = self.skeleton.forward_kinematics(states)
        return _landmark_points(np.ascontiguousarray(transforms), *self._layout)

    def log_likelihood(self, states: np.ndarray | None, keypoints: np.ndarray | None,
                       joints: np.ndarray | None = None,
                       transforms: np.ndarray | None = None) -> np.ndarray:
        """log p (N,) of states (N, D) given one frame's ``keypoints`` (C, 33, 3), 0 where
        there are none; ``joints`` (N, J, 3) and ``transforms`` (N, J, 4, 4): the states'
        kinematics if known (both given: ``states`` may be None). A compiled kernel;
        :meth:`log_likelihood_reference` is the same in numpy."""
        states = np.atleast_2d(states) if transforms is None or joints is None else None
        out = np.zeros(len(joints) if states is None else len(states))
        if keypoints is None:
            return out
        if len(keypoints) != len(self._Ks):
            raise InputError(f"keypoints of {len(keypoints)} cameras for a likelihood of "
                             f"{len(self._Ks)}")
        detected = np.ascontiguousarray(keypoints[:, self.landmarks], dtype=np.float64)
        points = np.ascontiguousarray(self.points(states, joints, transforms),
                                      dtype=np.float64)
        _keypoint_kernel(points, detected, self._Ks, self._dists, self._Rs, self._ts,
                         self.sigma, self.settings.weight, self.settings.min_visibility, out)
        return out

    def log_likelihood_reference(self, states: np.ndarray, keypoints: np.ndarray | None
                                 ) -> np.ndarray:
        """:meth:`log_likelihood` in plain numpy, camera by camera (for tests)."""
        states = np.atleast_2d(states)
        out = np.zeros(len(states))
        if keypoints is None:
            return out
        s = self.settings
        transforms, joints = self.skeleton.forward_kinematics_numpy(states)
        points = (landmark_positions(self.skeleton, transforms, joints, self.names)
                  if s.landmark_offsets else joints[:, self.joints])  # (N, K, 3)
        for camera, seen in zip(self.cameras, keypoints, strict=True):
            detected = seen[self.landmarks]
            use = detected[:, 2] >= s.min_visibility
            if not use.any():
                continue
            local = camera.to_camera(points[:, use])
            pixels = camera.project(points[:, use])
            depth = np.maximum(local[..., 2], 1e-3)
            error = np.linalg.norm(pixels - detected[use, :2], axis=-1) * depth / camera.K[0, 0]
            loss = np.log1p((error / self.sigma[use]) ** 2)
            loss = np.where(np.isfinite(loss), loss, BEHIND_LOSS)  # behind the camera
            out -= s.weight * loss @ detected[use, 2].astype(float)
        return out


@numba.njit(cache=True, error_model="numpy")
def _landmark_points(transforms, index, parents, offsets):
    """:func:`pfmocap.vision.keypoints.landmark_positions` of world transforms
    (N, J, 4, 4), compiled (its sums in another order than numpy's einsum: equal to
    ~1e-16): each landmark k at its joint index[k], plus offsets[k] turned by its
    parent's rotation."""
    out = np.empty((transforms.shape[0], index.shape[0], 3))
    for n in range(transforms.shape[0]):
        for k in range(index.shape[0]):
            j, p = index[k], parents[k]
            for a in range(3):
                out[n, k, a] = transforms[n, j, a, 3] + (
                    transforms[n, p, a, 0] * offsets[k, 0] + transforms[n, p, a, 1]
                    * offsets[k, 1] + transforms[n, p, a, 2] * offsets[k, 2])
    return out


@numba.njit(cache=True, error_model="numpy")
def _keypoint_kernel(points, detected, Ks, dists, Rs, ts, sigma, weight, min_visibility, out):
    """out[n] = − weight Σ_c Σ_k v log(1 + (e/σ_k)²) (see the module's docstring)."""
    n_states, n_points = points.shape[0], points.shape[1]
    for c in range(detected.shape[0]):
        camera = camera_scalars(Ks[c], dists[c], Rs[c], ts[c])
        fx = Ks[c, 0, 0]
        for k in range(n_points):
            visibility = detected[c, k, 2]
            if not visibility >= min_visibility:  # NaN too
                continue
            u_seen, v_seen = detected[c, k, 0], detected[c, k, 1]
            for n in range(n_states):
                u, v, cz = pixel_of(camera, points[n, k, 0], points[n, k, 1], points[n, k, 2])
                if cz <= 1e-9:
                    loss = BEHIND_LOSS
                else:
                    depth = max(cz, 1e-3)
                    error = np.sqrt((u - u_seen) ** 2 + (v - v_seen) ** 2) * depth / fx
                    loss = np.log1p((error / sigma[k]) ** 2)
                out[n] -= weight * visibility * loss


class WithKeypoints:
    """An image likelihood plus the keypoint term: the same interface (``log_likelihood``,
    ``at_level``, and the image likelihood's attributes)."""

    def __init__(self, image_likelihood, settings: KeypointSettings = KeypointSettings()
                 ) -> None:
        self.image = image_likelihood
        self.keypoint_settings = settings
        self.term = KeypointTerm(image_likelihood.skeleton, image_likelihood.cameras, settings)
        self.kind = f"{image_likelihood.kind}+keypoints"

    def __getattr__(self, name: str):
        if name == "image":  # not yet set (copying, unpickling)
            raise AttributeError(name)
        return getattr(self.image, name)

    def at_level(self, level: int) -> WithKeypoints:
        """The same, its image likelihood at pyramid ``level``."""
        return WithKeypoints(self.image.at_level(level), self.keypoint_settings)

    def with_shape(self, beta: np.ndarray, chain=None) -> WithKeypoints:
        """The same of another shape (the image likelihood's ``with_shape``; the keypoint
        term's landmarks and cameras kept, its skeleton the new shape's)."""
        out = copy.copy(self)
        out.image = self.image.with_shape(beta, chain)
        out.term = copy.copy(self.term)
        out.term.skeleton = out.image.skeleton
        return out

    def log_likelihood(self, states: np.ndarray, observation) -> np.ndarray:
        """The image likelihood's log p plus the keypoints' (N,)."""
        keypoints = getattr(observation, "keypoints", None)
        if keypoints is None:
            return self.image.log_likelihood(states, observation)
        states = np.atleast_2d(states)
        if hasattr(self.image, "log_likelihood_of_transforms"):  # the kinematics done once
            return self.log_likelihood_of_transforms(
                self.skeleton.forward_kinematics(states)[0], observation)
        return self.image.log_likelihood(states, observation) + \
            self.term.log_likelihood(states, keypoints)

    def log_likelihood_of_transforms(self, transforms: np.ndarray, observation) -> np.ndarray:
        """:meth:`log_likelihood` of the states' joint transforms (N, J, 4, 4), where the
        image likelihood scores transforms too."""
        out = self.image.log_likelihood_of_transforms(transforms, observation)
        keypoints = getattr(observation, "keypoints", None)
        if keypoints is None:
            return out
        return out + self.term.log_likelihood(None, keypoints, transforms[..., :3, 3],
                                              transforms)
