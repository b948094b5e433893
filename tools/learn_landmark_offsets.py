"""Where BlazePose puts each joint's landmark relative to the skeleton's joint (and the
heels' and toe tips' relative to the toe joints), learnt on synthetic sessions with truth.

For each clip: a synthetic session (``pfmocap synth``, humaneva4, ``--fps``, realistic
noise, a shape of its own) and its keypoints (``pfmocap keypoints``), kept in ``--work``.
At every frame the landmarks of three or more cameras that agree are triangulated; each
one's offset from the true joint is taken in the frame of the joint's parent (the bone
that ends at the joint: the shin for the ankle), whose axes at rest are the world's
(T-pose, z up, facing −y). The per-joint median (x, y, z, metres) is written to
``src/pfmocap/vision/data/landmark_offsets.json`` with the sessions it came from.

    .venv/bin/python tools/learn_landmark_offsets.py [--work /tmp/landmarks] [--clips …]
"""

from __future__ import annotations

import argparse
import datetime
import json
from pathlib import Path

import numpy as np

from pfmocap import cli
from pfmocap.body import load_body_model
from pfmocap.io.session import load_session
from pfmocap.vision.keypoints import landmark_sites, triangulate_joints

ROOT = Path(__file__).resolve().parents[1]
MOCAP = ROOT.parent / "shared" / "data" / "mocap"
OUT = ROOT / "src" / "pfmocap" / "vision" / "data" / "landmark_offsets.json"


def _run(arguments: list[str]) -> None:
    if cli.main(arguments) != 0:
        raise SystemExit(f"`pfmocap {' '.join(arguments)}` failed")


def offsets_of(session) -> dict[str, list[np.ndarray]]:
    """Each landmark's offsets from its joint (its parent's frame, metres), one a frame it
    was seen: the joints' and the feet's (:func:`pfmocap.vision.keypoints.landmark_sites`)."""
    truth = session.truth
    model = load_body_model(str(truth["model"]))
    skeleton = model.skeleton_for(truth["shape"])
    transforms, joints = skeleton.forward_kinematics(truth["states"])
    names = skeleton.joint_names
    sites = landmark_sites()
    which = {site: landmark for site, (_, landmark) in sites.items()}
    found: dict[str, list[np.ndarray]] = {}
    for t in range(session.n_frames):
        seen = triangulate_joints(session.keypoints, session.cameras, t, which=which)
        for site, point in seen.items():
            joint = sites[site][0]
            j = names.index(joint)
            R = transforms[t, skeleton.parents[j], :3, :3]
            found.setdefault(site, []).append(R.T @ (point - joints[t, j]))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/landmarks"))
    parser.add_argument("--clips", nargs="*", default=None,
                        help="BVH clips (default: the benchmark's, ../shared/data/mocap)")
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    clips = [Path(c) for c in args.clips] if args.clips else sorted(MOCAP.glob("*.bvh"))
    samples: dict[str, list[np.ndarray]] = {}
    sources = []
    for k, clip in enumerate(clips):
        from pfmocap.io.bvh import read_bvh

        folder = args.work / clip.stem
        if not (folder / "keypoints.npz").is_file():
            stop = int(round(args.seconds * read_bvh(clip).fps))
            _run(["synth", str(clip), "--out", str(folder), "--frames", f"0:{stop}", "--fps",
                  str(args.fps), "--shape-seed", str(100 + k), "--seed", str(100 + k),
                  "--overwrite", "--quiet"])
            _run(["keypoints", str(folder), "--quiet"])
        session = load_session(folder)
        for joint, found in offsets_of(session).items():
            samples.setdefault(joint, []).extend(found)
        sources.append({"clip": clip.name, "frames": session.n_frames})
        print(f"{clip.stem}: {session.n_frames} frames", flush=True)
    table = {}
    print("| landmark | joint | frames | offset in the joint's parent's frame x / y / z (mm) "
          "| |offset| median (mm) |")
    print("|---|---|---:|---|---:|")
    for joint, (on, _) in landmark_sites().items():
        found = np.array(samples.get(joint, []))
        if len(found) == 0:
            continue
        median = np.median(found, axis=0)
        table[joint] = [round(float(v), 4) for v in median]
        print(f"| {joint} | {on} | {len(found)} | "
              + " / ".join(f"{1000 * v:+.0f}" for v in median)
              + f" | {1000 * np.median(np.linalg.norm(found, axis=1)):.0f} |")
    document = {"detector": "mediapipe-blazepose-full-0.10.14",
                "frame": "the joint's parent's, world axes at rest (T-pose, z up, facing -y)",
                "units": "m", "made": datetime.date.today().isoformat(),
                "by": "tools/learn_landmark_offsets.py", "fps": args.fps,
                "rig": "humaneva4", "noise": "realistic", "sessions": sources,
                "offsets": table}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(document, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
