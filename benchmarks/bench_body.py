"""Posing speed of the body models and their tracking proxies: vertices posed per second
for N = 1, 64, 512 bodies.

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
    print("| model | surface | vertices | triangles | bodies | median time (ms) | vertices/s |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for model in (load_body_model("pca"), load_body_model("needle"),
                  load_body_model("bodytrack", SHAPE)):
        run(model, model, "full")
        if model.tracking_proxy() is not model:
            run(model, model.tracking_proxy(), "proxy")


def run(model, surface, label: str) -> None:
    beta = model.default_shape()
    n_vertices = surface.vertices(beta, model.skeleton.rest_state(1)).shape[1]
    for n in (1, 64, 512):
        states = np.random.default_rng(0).normal(0.0, 0.3, (n, model.skeleton.layout.size))
        median = median_time(lambda s=states: surface.vertices(beta, s), 15 if n < 512 else 5)
        print(f"| {model.name} | {label} | {n_vertices} | {len(surface.faces)} | {n} "
              f"| {median * 1e3:.2f} | {n * n_vertices / median:,.0f} |")


if __name__ == "__main__":
    main()
