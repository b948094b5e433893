"""A .blend of a tracked result: the skinned subject playing its motion at the capture
rate, and — given its session — the cameras with their pictures as backgrounds.

Blender's Python (``bpy``, on PyPI for Python 3.11, needs numpy < 2) cannot share
pfmocap's environment, so the scene is built by :mod:`pfmocap.io.blend_scene` in a
separate Python: ``$PFMOCAP_BLENDER_PYTHON`` (a Python with bpy; ``make install-blender``
makes ``.venv-blender``), or Blender itself (``blender`` on the PATH, run headless).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pfmocap.errors import InputError
from pfmocap.files import atomic_output

SCRIPT = Path(__file__).with_name("blend_scene.py")
BLENDER_PYTHON = "PFMOCAP_BLENDER_PYTHON"


def blender_command() -> list[str]:
    """How to run the scene script: a Python with bpy, or Blender headless."""
    python = os.environ.get(BLENDER_PYTHON)
    if python:
        if not Path(python).is_file():
            raise InputError(f"${BLENDER_PYTHON}={python}: no such file")
        return [python, str(SCRIPT)]
    blender = shutil.which("blender")
    if blender:
        return [blender, "--background", "--factory-startup", "--python", str(SCRIPT), "--"]
    raise InputError("the .blend export needs Blender's Python: set $PFMOCAP_BLENDER_PYTHON "
                     "to a Python 3.11 with bpy (pip install bpy; `make install-blender` "
                     "makes .venv-blender) or put blender on the PATH")


def write_blend(path: str | os.PathLike, saved, model, fps: float, session=None) -> Path:
    """The result as a .blend at ``path`` (written whole, then renamed)."""
    from pfmocap.io.gltf import write_glb

    if model is None or not hasattr(model, "skin_weights"):
        raise InputError("the .blend export needs the skinned (pca) body model")
    command = blender_command()
    path = Path(path)
    states = saved.arrays["states"]
    with tempfile.TemporaryDirectory(prefix="pfmocap-blend-") as work:
        glb = write_glb(Path(work) / "subject.glb", model, saved.arrays["shape"], states, fps)
        cameras = [] if session is None else camera_specs(session, saved)
        with atomic_output(path) as temporary:
            spec = {"glb": str(glb), "out": str(Path(temporary).resolve()), "fps": fps,
                    "frames": int(len(states)), "cameras": cameras}
            (Path(work) / "spec.json").write_text(json.dumps(spec))
            done = subprocess.run([*command, str(Path(work) / "spec.json")],
                                  capture_output=True, text=True)
            if done.returncode or not Path(temporary).is_file():
                raise InputError(f"Blender could not write {path}:\n"
                                 f"{(done.stderr or done.stdout)[-1500:]}")
    return path


def camera_specs(session, saved) -> list[dict]:
    """Each camera's intrinsics, pose and pictures, as the scene script reads them."""
    first = int(np.asarray(saved.arrays["frames"])[0]) + session.first_frame
    specs = []
    for camera in session.cameras:
        source = session.frames_by_camera.get(camera.name)
        background = None
        if source is not None and source.source.is_dir():
            image = source.image_path(first)
            if image is not None:
                background = {"kind": "sequence", "path": str(image.resolve()), "offset": 0}
        elif source is not None:
            background = {"kind": "movie", "path": str(source.source.resolve()),
                          "offset": first}
        specs.append({"name": camera.name, "K": np.asarray(camera.K).tolist(),
                      "R": np.asarray(camera.R).tolist(), "t": np.asarray(camera.t).tolist(),
                      "size": [int(v) for v in camera.size], "background": background})
    return specs
