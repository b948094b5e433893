"""Speed of forward kinematics of the standard skeleton (goal: 10⁴ poses in under 20 ms).

    make bench-kinematics          # or: python benchmarks/bench_kinematics.py
"""

from __future__ import annotations

import numpy as np

from pfmocap.body.skeletons import standard
from timing import median_time


def main() -> None:
    print("| skeleton | balls | poses | median time (ms) | per pose (µs) |")
    print("|---|---|---:|---:|---:|")
    for parameterisation in ("euler", "expmap"):
        skeleton = standard(parameterisation)
        for n in (10**3, 10**4):
            rng = np.random.default_rng(0)
            states = rng.normal(0.0, 0.3, (n, skeleton.layout.size))
            median = median_time(lambda s=states, k=skeleton: k.forward_kinematics(s), 15)
            print(f"| standard, {skeleton.n_joints} joints, {skeleton.layout.size} DOF "
                  f"| {parameterisation} | {n:,} | {median * 1e3:.1f} | {median / n * 1e6:.2f} |")


if __name__ == "__main__":
    main()
