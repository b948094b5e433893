"""Posing speed of the body models: vertices posed per second for N = 1, 64, 512 bodies.

    make bench-body                # or: python benchmarks/bench_body.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pfmocap.body import load_body_model
from timing import median_time

SHAPE = (Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bodytrack"
         / "sequenceB_1" / "BodyShapeParameters.txt")


def main() -> None:
    print("| model | vertices | bodies | median time (ms) | vertices/s |")
    print("|---|---:|---:|---:|---:|")
    for model in (load_body_model("pca"), load_body_model("bodytrack", SHAPE)):
        run(model)


def run(model) -> None:
    beta = model.default_shape()
    n_vertices = model.vertices(beta, model.skeleton.rest_state(1)).shape[1]
    for n in (1, 64, 512):
        states = np.random.default_rng(0).normal(0.0, 0.3, (n, model.skeleton.layout.size))
        median = median_time(lambda s=states: model.vertices(beta, s), 15 if n < 512 else 5)
        print(f"| {model.name} | {n_vertices} | {n} | {median * 1e3:.2f} "
              f"| {n * n_vertices / median:,.0f} |")


if __name__ == "__main__":
    main()
