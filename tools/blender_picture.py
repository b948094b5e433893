"""The README's Blender picture: a result's .blend rendered by Blender (Cycles) through one
of the session's cameras at half size, laid over that camera's picture of the frame.

    python tools/blender_picture.py RESULT SESSION --camera cam01 --frame 50 --out PNG

Needs Blender's Python ($PFMOCAP_BLENDER_PYTHON, e.g. .venv-blender/bin/python from
``make install-blender``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
from pathlib import Path

import cv2
import numpy as np

from pfmocap import pipeline
from pfmocap.io.results import read_result
from pfmocap.io.session import load_session


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result")
    parser.add_argument("session")
    parser.add_argument("--camera", required=True)
    parser.add_argument("--frame", type=int, default=0, help="the result's frame")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    python = os.environ.get("PFMOCAP_BLENDER_PYTHON")
    if not python:
        raise SystemExit("set PFMOCAP_BLENDER_PYTHON to a Python with bpy")
    with tempfile.TemporaryDirectory() as work:
        scene = pipeline.export(args.result, "blend", Path(work) / "scene.blend",
                                session=args.session)
        render = Path(work) / "render.png"
        subprocess.run([python, str(Path(__file__).with_name("blender_render.py")),
                        str(scene), args.camera, str(args.frame), str(render),
                        str(args.samples)], check=True, capture_output=True)
        layer = cv2.imread(str(render), cv2.IMREAD_UNCHANGED).astype(np.float32) / 255.0
    session = load_session(args.session)
    frame = int(read_result(args.result).arrays["frames"][args.frame])
    picture = session.picture(frame, args.camera)
    height, width = layer.shape[:2]  # rendered at half the camera's size
    picture = cv2.resize(picture, (width, height), interpolation=cv2.INTER_AREA)
    picture = picture.astype(np.float32) / 255.0
    alpha = layer[..., 3:4]
    blended = picture * (1 - alpha) + layer[..., :3] * alpha
    cv2.imwrite(args.out, np.clip(blended * 255, 0, 255).astype(np.uint8))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
