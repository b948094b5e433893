"""Likelihood speed: evaluations per second of both kinds, on one core and on two.

* ``bodytrack`` on PARSEC bodytrack's real frame (4 cameras × 10 cylinders, 640 × 480),
  4000 particles perturbed by the σ of PoseParameters.txt round the reference pose;
* ``silhouette+edge`` with the pca body on a ``humaneva4`` synthetic frame (656 × 490,
  compared at pyramid level 3, the likelihood's default, and at level 2, the
  tracker's), 1000 particles round the true pose.

Each configuration runs in its own process (NUMBA_NUM_THREADS is read when numba
starts); a run is the median of 7 calls after a warm-up, and the table gives the median
of 5 runs of each, interleaved, with their range. Then where the time goes, and the
floor: what one evaluation must at least read.

    make bench-likelihood          # or: python benchmarks/bench_likelihood.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
REPEATS = 7
ROUNDS = 5
#: silhouette+edge at the likelihood's default level and at the tracker's
LEVELS = {"silhouette+edge": 3, "silhouette+edge level 2": 2}


def bodytrack_setup():
    from pfmocap.body import load_body_model
    from pfmocap.body.skeletons import BODYTRACK_ORDER
    from pfmocap.io.bodytrack import read_pose_parameters, read_poses
    from pfmocap.io.session import load_session
    from pfmocap.likelihood.bodytrack import BodytrackLikelihood
    from pfmocap.vision.observation import observe

    folder = SHARED / "bodytrack" / "sequenceB_1"
    session = load_session(folder)
    model = load_body_model("bodytrack", folder / "BodyShapeParameters.txt")
    likelihood = BodytrackLikelihood(model, model.default_shape(), session.cameras)
    reference = read_poses(SHARED / "bodytrack" / "reference_output" / "poses_4000p_5l.txt")[0]
    sigma = read_pose_parameters(folder / "PoseParameters.txt").sigma[BODYTRACK_ORDER].copy()
    sigma[:3] /= 1000.0
    states = reference + np.random.default_rng(0).normal(0, 1, (4000, 31)) * sigma
    return likelihood, observe(session, 0), states


def silhouette_setup(session_dir: Path, level: int):
    from pfmocap.body import load_body_model
    from pfmocap.io.session import load_session
    from pfmocap.likelihood.silhouette_edge import (
        SilhouetteEdgeLikelihood,
        SilhouetteEdgeSettings,
    )
    from pfmocap.vision.observation import observe

    session = load_session(session_dir)
    model = load_body_model("pca")
    likelihood = SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras,
                                          SilhouetteEdgeSettings(level=level))
    truth = session.truth["states"][5]
    layout = model.skeleton.layout
    sd = np.r_[[0.01] * 3, [0.02] * 3, [0.05] * (layout.size - 6)]
    states = layout.clip(truth + np.random.default_rng(0).normal(0, 1, (1000, layout.size)) * sd)
    return likelihood, observe(session, 5), states


def measure(kind: str, session_dir: str) -> dict:
    from timing import median_time

    likelihood, observation, states = (bodytrack_setup() if kind == "bodytrack"
                                       else silhouette_setup(Path(session_dir), LEVELS[kind]))
    median = median_time(lambda: likelihood.log_likelihood(states, observation), REPEATS)
    row = {"kind": kind, "particles": len(states), "median_ms": median * 1e3}
    skeleton = likelihood.model.skeleton_for(likelihood.beta)
    row["fk_ms"] = median_time(lambda: skeleton.forward_kinematics(states), REPEATS) * 1e3
    return row


def sample_counts() -> dict:
    """Samples one bodytrack evaluation reads at the reference pose (the floor's size)."""
    from pfmocap.likelihood.bodytrack import (
        EDGE_STEP,
        INSIDE_STEP_H,
        INSIDE_STEP_V,
        part_frames,
        part_geometry,
        quad_corners,
    )

    likelihood, _, states = bodytrack_setup()
    frames = part_frames(likelihood.model, likelihood.beta, states[:1])[0]
    geometry = part_geometry(likelihood.model, likelihood.beta)
    edge = inside = 0
    for camera in likelihood.cameras:
        for frame, part in zip(frames, geometry, strict=True):
            p = camera.project(quad_corners(frame, part, camera.centre))
            for a, b in ((0, 1), (2, 3)):
                edge += max(int(np.hypot(*(p[b] - p[a])) / EDGE_STEP + 0.5), 4) + 1
            s1, s2 = p[1] - p[0], p[2] - p[3]
            middle = (p[0] + s1 / 2) - (p[3] + s2 / 2)
            inside += (max(int(np.hypot(*s1) / INSIDE_STEP_V + 0.5), 4) + 1) * max(
                int(np.hypot(*middle) / INSIDE_STEP_H + 0.5), 4)
    return {"edge": edge, "inside": inside}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--one":
        print(json.dumps(measure(sys.argv[2], sys.argv[3])))
        return
    from pfmocap.synth.generate import synthesise

    folder = Path(tempfile.mkdtemp()) / "session"
    synthesise(SHARED / "mocap" / "131_01.bvh", folder, frames=slice(0, 120), fps=60,
               noise="realistic", progress=False)
    configurations = [(kind, threads) for kind in ("bodytrack", *LEVELS) for threads in (1, 2)]
    runs = {c: [] for c in configurations}
    for _ in range(ROUNDS):  # rounds interleaved: the machine's slow spells hit all alike
        for kind, threads in configurations:
            env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
            out = subprocess.run([sys.executable, __file__, "--one", kind, str(folder)],
                                 env=env, capture_output=True, text=True, check=True,
                                 cwd=Path(__file__).parent)
            runs[kind, threads].append(json.loads(out.stdout.strip().splitlines()[-1]))
    rows = []
    for (kind, threads), measured in runs.items():
        medians = sorted(r["median_ms"] for r in measured)
        rows.append({"kind": kind, "threads": threads, "particles": measured[0]["particles"],
                     "median_ms": float(np.median(medians)), "low_ms": medians[0],
                     "high_ms": medians[-1],
                     "fk_ms": float(np.median([r["fk_ms"] for r in measured]))})
    print(f"medians of {ROUNDS} runs (each the median of {REPEATS} calls), their range "
          "in brackets\n")
    print("| likelihood | data | particles | threads | median (ms) | evaluations/s "
          "| µs/evaluation | FK alone (µs) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    data = {"bodytrack": "real frame, 4 × 640×480, 10 cylinders",
            **{kind: f"humaneva4 synthetic, 4 × 656×490, level {level}, 84 frusta"
               for kind, level in LEVELS.items()}}
    for row in rows:
        n = row["particles"]
        print(f"| {row['kind']} | {data[row['kind']]} | {n} | {row['threads']} "
              f"| {row['median_ms']:.1f} [{row['low_ms']:.1f}–{row['high_ms']:.1f}] "
              f"| {n / row['median_ms'] * 1e3:,.0f} "
              f"| {row['median_ms'] / n * 1e3:.2f} | {row['fk_ms'] / n * 1e3:.2f} |")
    counts = sample_counts()
    one_core = next(r for r in rows if r["kind"] == "bodytrack" and r["threads"] == 1)
    per_eval_ns = one_core["median_ms"] / one_core["particles"] * 1e6
    samples = counts["edge"] + counts["inside"]
    print(f"\nbodytrack floor: one evaluation reads {counts['edge']} edge-map and "
          f"{counts['inside']} mask samples ({samples} bytes, scattered over 4 pictures) "
          f"and projects 160 points; measured {per_eval_ns / samples:.1f} ns a sample, "
          f"the forward kinematics included (the kernel runs it; alone it costs "
          f"{one_core['fk_ms'] / one_core['particles'] * 1e3:.2f} µs)")


if __name__ == "__main__":
    main()
