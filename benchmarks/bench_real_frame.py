"""The real frame of PARSEC bodytrack: automatic initialisation against the reference.

Initialises the primitive model (its given shape), or with ``--model pca`` the
data-driven body (shape estimated too), from no initial pose on ``sequenceB_1`` and
prints, per camera, the IoU of its silhouette with the FG masks next to that of the
reference implementation's pose (``reference_output/``, primitive model), and the
mean joint distance between the two poses (over :data:`PLACED_ALIKE`, the joints both
skeletons put at the same point of the body, and over all of the same name); writes an
overlay of both on the four pictures (yellow: found, cyan: reference). With
``--keypoints``, MediaPipe's 2D keypoints of the frame are found first (in memory: the
sequence's folder is read-only) and the initialisation uses them too.

    make bench-real-frame     # or: python benchmarks/bench_real_frame.py [--model pca]
                              #         [--keypoints]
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
from pfmocap.vision.keypoints import detect_keypoints
from pfmocap.vision.raster import intersection_over_union, rasterise

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bodytrack"
#: the joints that bodytrack's skeleton and pfmocap's standard one place at the same point
#: of the body: the limbs' and the pelvis and neck. bodytrack's thorax is at its pelvis,
#: and its head and clavicles at the base of its neck (the standard skeleton's thorax is
#: in the chest, 36 cm up, its head at the skull's base, 10 cm above its neck).
PLACED_ALIKE = ("pelvis", "neck", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow",
                "r_wrist", "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")


def silhouettes(model, beta, state, cameras):
    vertices = model.vertices(beta, state[None])[0]
    return [rasterise(c.project(vertices), model.faces, c.size) for c in cameras]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--layers", type=int, default=12)
    parser.add_argument("--model", choices=("bodytrack", "pca"), default="bodytrack")
    parser.add_argument("--keypoints", action="store_true",
                        help="find the frame's 2D keypoints and use them too")
    parser.add_argument("--out", type=Path, default=None,
                        help="overlay image (default real_frame_overlay_MODEL.png)")
    args = parser.parse_args()
    out = args.out or Path(f"real_frame_overlay_{args.model}.png")
    folder = DATA / "sequenceB_1"
    session = load_session(folder)
    primitive = load_body_model("bodytrack", folder / "BodyShapeParameters.txt")
    model = primitive if args.model == "bodytrack" else load_body_model("pca")
    reference = read_poses(DATA / "reference_output" / "poses_4000p_5l.txt")[0]
    started = time.perf_counter()
    if args.keypoints:
        session.attach_keypoints(detect_keypoints(session, progress=False))
    found = initialise(session, model, frames=[0], n_particles=args.particles,
                       n_layers=args.layers, progress=False, keypoints=args.keypoints)
    seconds = time.perf_counter() - started
    ours = silhouettes(model, found.shape, found.initial_state, session.cameras)
    theirs = silhouettes(primitive, primitive.default_shape(), reference, session.cameras)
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
    found_joints = model.skeleton_for(found.shape).joint_positions(found.initial_state[None])[0]
    reference_joints = primitive.skeleton_for(primitive.default_shape()).joint_positions(
        reference[None])[0]
    names = model.skeleton.joint_names
    common = [n for n in primitive.skeleton.joint_names if n in names]
    per_joint = {n: np.linalg.norm(found_joints[names.index(n)] - reference_joints[
        primitive.skeleton.joint_names.index(n)]) for n in common}
    alike = [n for n in common if n in PLACED_ALIKE]
    distance = np.mean([per_joint[n] for n in alike])
    cue = "silhouettes, edges and 2D keypoints" if args.keypoints else "silhouettes and edges"
    print(f"\n{args.model} model on {cue}: found in {seconds:.1f} s "
          f"({args.particles} particles × {args.layers} layers); "
          f"mean distance of the {len(alike)} joints both skeletons place alike to the "
          f"reference pose {distance * 1000:.0f} mm (of all {len(common)} of the same name "
          f"{np.mean(list(per_joint.values())) * 1000:.0f} mm); height "
          f"{found.measurements.get('height', float('nan')):.3f} m")
    print("per joint (mm): " + ", ".join(f"{n} {d * 1000:.0f}" for n, d in
                                         sorted(per_joint.items(), key=lambda kv: -kv[1])))
    tiles = []
    for c in range(len(session.cameras)):
        picture = cv2.cvtColor(session.frame(0, c), cv2.COLOR_GRAY2BGR)
        for silhouette, colour in ((theirs[c], (255, 255, 0)), (ours[c], (0, 255, 255))):
            contours, _ = cv2.findContours(silhouette.astype(np.uint8), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(picture, contours, -1, colour, 1)
        tiles.append(picture)
    overlay = np.vstack([np.hstack(tiles[:2]), np.hstack(tiles[2:])])
    cv2.imwrite(str(out), overlay)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
