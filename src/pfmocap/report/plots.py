"""Plots of a result over time (matplotlib, no display needed): the per-joint error when
the truth is known, the log-likelihood, the ESS and the joints' spread."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pfmocap.io.files import atomic_output


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_diagnostics(path: str | os.PathLike, frames: np.ndarray, log_likelihood: np.ndarray,
                     ess: np.ndarray, spread_mm: np.ndarray, n_particles: int | None = None,
                     errors_mm: np.ndarray | None = None, joint_names: list[str] | None = None
                     ) -> Path:
    """One PNG: error per frame and joint (when given), log-likelihood, ESS, spread."""
    plt = _figure()
    panels = 4 if errors_mm is not None else 3
    figure, axes = plt.subplots(panels, 1, figsize=(9, 2.4 * panels), sharex=True)
    k = 0
    if errors_mm is not None:
        axes[0].plot(frames, errors_mm.mean(axis=1), color="black", lw=2, label="mean")
        for j in np.argsort(-errors_mm.mean(axis=0))[:4]:
            label = joint_names[j] if joint_names else f"joint {j}"
            axes[0].plot(frames, errors_mm[:, j], lw=1, label=label)
        axes[0].set_ylabel("error (mm)")
        axes[0].legend(fontsize=7, ncol=5)
        k = 1
    axes[k].plot(frames, log_likelihood)
    axes[k].set_ylabel("log-likelihood")
    axes[k + 1].plot(frames, ess)
    if n_particles:
        axes[k + 1].axhline(n_particles, color="grey", lw=0.5)
    axes[k + 1].set_ylabel("ESS")
    axes[k + 2].plot(frames, spread_mm.mean(axis=1))
    axes[k + 2].set_ylabel("joint spread (mm)")
    axes[-1].set_xlabel("frame")
    figure.tight_layout()
    path = Path(path)
    with atomic_output(path) as temporary:
        figure.savefig(temporary, format="png", dpi=90)
    plt.close(figure)
    return path
