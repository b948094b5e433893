"""Retargeting every shared clip onto the standard skeleton: accuracy and speed.

Goal (issue 3): mean joint residual under 15 mm on every clip, at least 200
frames per second on one core.

    make bench-retarget            # or: python benchmarks/bench_retarget.py [--frames N]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pfmocap.body.retarget import retarget_clip
from pfmocap.body.skeletons import standard
from pfmocap.io.bvh import read_bvh

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "mocap"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=None, help="first N frames of each clip")
    args = parser.parse_args()
    print("| clip | frames | mean residual (mm) | worst joint (mean mm) | frames/s |")
    print("|---|---:|---:|---|---:|")
    for path in sorted(DATA.glob("*.bvh")):
        clip = read_bvh(path)
        frames = slice(0, args.frames)
        start = time.perf_counter()
        result = retarget_clip(clip, standard("expmap"), frames=frames)
        elapsed = time.perf_counter() - start
        worst, value = max(result.per_joint_mm.items(), key=lambda item: item[1])
        print(f"| {path.name} | {len(result.states)} | {result.mean_residual_mm:.1f} "
              f"| {worst} ({value:.1f}) | {len(result.states) / elapsed:.0f} |")


if __name__ == "__main__":
    main()
