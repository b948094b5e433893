"""The polish's own helpers (the polish itself is tested with the initialiser)."""

import threading

import numpy as np

from pfmocap.tracking import polish


def test_cma_is_imported_in_a_thread_and_a_failure_is_left_to_the_polish(monkeypatch):
    imported = []

    def import_module(name):
        imported.append((name, threading.current_thread().name))
        raise ImportError(name)  # as where cma is missing: nothing raised in the thread

    monkeypatch.setattr(polish.importlib, "import_module", import_module)
    thread = polish.import_cma_in_background()
    thread.join(timeout=10)
    assert not thread.is_alive() and thread.daemon
    assert imported == [("cma", "pfmocap-import-cma")]


def test_pose_steps_are_those_of_translation_rotation_and_angles():
    steps = polish.pose_steps(8)
    translation, rotation, angle = polish.POSE_STEPS
    np.testing.assert_array_equal(steps, [translation] * 3 + [rotation] * 3 + [angle] * 2)
