"""Rendering speed of synthetic sessions: the full pca body (27,420 triangles) in the four
656×490 cameras of the humaneva4 rig, and a whole synth frame (render, noise, PNG files).

    make bench-render                # or: python benchmarks/bench_render.py
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

from pfmocap.geometry.rigs import named_rig
from pfmocap.synth.generate import make_subject
from pfmocap.synth.noise import noisy_image, noisy_mask, preset
from pfmocap.synth.render import render, room_background, vertex_normals
from timing import median_time

REPEATS = 15


def main() -> None:
    subject = make_subject(shape_seed=0, height=None, seed=0)
    model, beta = subject.model, subject.beta
    rig = named_rig("humaneva4", focal=900)
    plates = [room_background(c, np.random.default_rng(i)) for i, c in enumerate(rig)]
    rng = np.random.default_rng(0)
    layout = model.skeleton.layout
    states = np.clip(rng.normal(0, 0.25, (REPEATS + 1, layout.size)), layout.lower, layout.upper)
    states[:, :6] = 0.0
    frame = iter(range(10**9))

    def one_frame() -> list:
        state = states[next(frame) % len(states)]
        vertices = model.vertices(beta, state[None], subject.clothing)[0]
        normals = vertex_normals(vertices, model.faces)
        return [render(c, vertices, model.faces, subject.face_labels, subject.colours, p,
                       normals) for c, p in zip(rig, plates, strict=True)]

    noise = preset("realistic")
    folder = Path(tempfile.mkdtemp())

    def synth_frame() -> None:
        for c, view in enumerate(one_frame()):
            cv2.imwrite(str(folder / f"f{c}.png"), noisy_image(view.image, noise, rng))
            cv2.imwrite(str(folder / f"m{c}.png"), noisy_mask(view.mask, noise, rng, view.shadow))

    print("| what | triangles | cameras | image | median per frame (ms) | frames/s |")
    print("|---|---:|---:|---|---:|---:|")
    for label, fn in (("pose + render", one_frame), ("synth frame (+ noise, PNG)", synth_frame)):
        median = median_time(fn, REPEATS)
        print(f"| {label} | {len(model.faces)} | {len(rig)} | 656×490 | {median * 1e3:.1f} "
              f"| {1 / median:.1f} |")


if __name__ == "__main__":
    main()
