"""Keypoints a perfect detector would find: joints projected into every camera, all seen."""

import numpy as np

from pfmocap.vision.keypoints import JOINT_LANDMARKS, empty_points


def exact_keypoints(cameras, positions: np.ndarray, names, landmarks=None) -> np.ndarray:
    """(F, C, 33, 3) keypoints of the joints ``positions`` (F, J, 3) named ``names``: each
    landmark of ``landmarks`` (joint → index; default :data:`JOINT_LANDMARKS`) at its
    joint's projection, visibility 1; the others NaN."""
    landmarks = JOINT_LANDMARKS if landmarks is None else landmarks
    names = list(names)
    positions = np.asarray(positions, dtype=float)
    points = empty_points(len(positions), len(cameras))
    for c, camera in enumerate(cameras):
        pixels = camera.project(positions.reshape(-1, 3)).reshape(len(positions), -1, 2)
        for joint, landmark in landmarks.items():
            points[:, c, landmark, :2] = pixels[:, names.index(joint)]
            points[:, c, landmark, 2] = 1.0
    return points
