"""The polish's own helpers (the polish itself is tested with the initialiser)."""

import numpy as np

from pfmocap.tracking import polish


def test_pose_steps_are_those_of_translation_rotation_and_angles():
    steps = polish.pose_steps(8)
    translation, rotation, angle = polish.POSE_STEPS
    np.testing.assert_array_equal(steps, [translation] * 3 + [rotation] * 3 + [angle] * 2)
