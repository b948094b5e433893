"""The real frame of PARSEC bodytrack: automatic initialisation against the reference.

Initialises the primitive model (its given shape) from no initial pose on
``sequenceB_1`` and prints, per camera, the IoU of its silhouette with the FG masks
next to that of the reference implementation's pose (``reference_output/``), and
the mean joint distance between the two poses; writes an overlay of both on the
four pictures (yellow: found, cyan: reference).

    make bench-real-frame     # or: python benchmarks/bench_real_frame.py [--out overlay.png]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from pfmocap.body import load_body_model
from pfmocap.io.bodytrack import read_poses
from pfmocap.io.session import load_session
from pfmocap.tracking.init import initialise
from pfmocap.vision.raster import intersection_over_union, rasterise

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bodytrack"


def silhouettes(model, beta, state, cameras):
    vertices = model.vertices(beta, state[None])[0]
    return [rasterise(c.project(vertices), model.faces, c.size) for c in cameras]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--layers", type=int, default=12)
    parser.add_argument("--out", type=Path, default=Path("real_frame_overlay.png"))
    args = parser.parse_args()
    folder = DATA / "sequenceB_1"
    session = load_session(folder)
    model = load_body_model("bodytrack", folder / "BodyShapeParameters.txt")
    reference = read_poses(DATA / "reference_output" / "poses_4000p_5l.txt")[0]
    started = time.perf_counter()
    found = initialise(session, model, frames=[0], n_particles=args.particles,
                       n_layers=args.layers, progress=False)
    seconds = time.perf_counter() - started
    beta = model.default_shape()
    ours = silhouettes(model, beta, found.initial_state, session.cameras)
    theirs = silhouettes(model, beta, reference, session.cameras)
    print("| camera | IoU, found from no initial pose | IoU, reference implementation |")
    print("|---|---:|---:|")
    rows = []
    for c, camera in enumerate(session.cameras):
        mask = session.mask(0, c)
        rows.append((intersection_over_union(ours[c], mask),
                     intersection_over_union(theirs[c], mask)))
        print(f"| {camera.name} | {rows[-1][0]:.3f} | {rows[-1][1]:.3f} |")
    means = np.mean(rows, axis=0)
    print(f"| mean | {means[0]:.3f} | {means[1]:.3f} |")
    distance = np.linalg.norm(model.joints(beta, found.initial_state[None])[0]
                              - model.joints(beta, reference[None])[0], axis=1).mean()
    print(f"\nfound in {seconds:.1f} s ({args.particles} particles × {args.layers} layers); "
          f"mean joint distance to the reference pose {distance * 1000:.0f} mm")
    tiles = []
    for c in range(len(session.cameras)):
        picture = cv2.cvtColor(session.frame(0, c), cv2.COLOR_GRAY2BGR)
        for silhouette, colour in ((theirs[c], (255, 255, 0)), (ours[c], (0, 255, 255))):
            contours, _ = cv2.findContours(silhouette.astype(np.uint8), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(picture, contours, -1, colour, 1)
        tiles.append(picture)
    overlay = np.vstack([np.hstack(tiles[:2]), np.hstack(tiles[2:])])
    cv2.imwrite(str(args.out), overlay)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
