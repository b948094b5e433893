"""A robust reprojection term of 2D body keypoints, added to an image likelihood.

For each camera c and keypoint k seen with visibility v_ck ≥ ``min_visibility``
(:mod:`pfmocap.vision.keypoints`), the joint it stands for is projected and its distance
from the detection, in pixels, is brought to metres at the joint's depth (× z / f), so one
σ means the same on any camera and resolution:

    log p(keypoints | x) = − weight Σ_c Σ_k v_ck log(1 + (e_ck / σ_k)²)

a Cauchy (Lorentzian) loss: a detection far off — a swapped limb, another person —
costs at most a few units, where a squared loss would let it pull the whole body. σ is
larger at the hips, whose landmarks sit above and outside the joint centres. On a
synthetic session (raised hands, humaneva4) the detector's landmarks lay 25–60 mm
(median) from the true joints at their depth (design notes).

Frames without keypoints add nothing, so the term can always be on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pfmocap.vision.keypoints import JOINT_LANDMARKS


@dataclass(frozen=True)
class KeypointSettings:
    weight: float = 1.0
    sigma: float = 0.05  # m, at the joint's depth
    hip_sigma: float = 0.08  # m
    min_visibility: float = 0.5


class KeypointTerm:
    """The keypoints' log-likelihood (see the module's docstring) of a skeleton's states."""

    def __init__(self, skeleton, cameras, settings: KeypointSettings = KeypointSettings()
                 ) -> None:
        names = skeleton.joint_names
        used = [(j, names.index(j), k) for j, k in JOINT_LANDMARKS.items() if j in names]
        self.skeleton, self.cameras, self.settings = skeleton, cameras, settings
        self.joints = np.array([i for _, i, _ in used], dtype=np.int64)
        self.landmarks = np.array([k for _, _, k in used], dtype=np.int64)
        self.sigma = np.array([settings.hip_sigma if j.endswith("_hip") else settings.sigma
                               for j, _, _ in used])

    def log_likelihood(self, states: np.ndarray, keypoints: np.ndarray | None,
                       joints: np.ndarray | None = None) -> np.ndarray:
        """log p (N,) of states (N, D) given one frame's ``keypoints`` (C, 33, 3), 0 where
        there are none; ``joints`` (N, J, 3): the states' joint positions if known."""
        states = np.atleast_2d(states)
        out = np.zeros(len(states))
        if keypoints is None:
            return out
        if joints is None:
            joints = self.skeleton.joint_positions(states)
        points = joints[:, self.joints]  # (N, K, 3)
        s = self.settings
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
            loss = np.where(np.isfinite(loss), loss, np.log1p(100.0))  # behind the camera
            out -= s.weight * loss @ detected[use, 2].astype(float)
        return out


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

    def log_likelihood(self, states: np.ndarray, observation) -> np.ndarray:
        """The image likelihood's log p plus the keypoints' (N,)."""
        out = self.image.log_likelihood(states, observation)
        keypoints = getattr(observation, "keypoints", None)
        if keypoints is not None:
            out = out + self.term.log_likelihood(states, keypoints)
        return out
