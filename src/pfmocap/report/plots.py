"""Plots of a result over time (matplotlib, no display needed): the per-joint error when
the truth is known, the log-likelihood, the ESS where it varies, the joints' spread, and
the IoU of the tracked silhouette with each camera's mask."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pfmocap.files import atomic_output


def _figure():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def ess_varies(ess: np.ndarray) -> bool:
    """Whether the recorded ESS tells anything: the annealed searches fix it at the survival
    rate × the particles (their last layer's β is chosen for that), SIR's varies."""
    ess = np.asarray(ess, dtype=float)
    return ess.size > 1 and bool(np.ptp(ess) > 1e-6 * max(1.0, float(np.abs(ess).max())))


def plot_diagnostics(path: str | os.PathLike, frames: np.ndarray, log_likelihood: np.ndarray,
                     ess: np.ndarray, spread_mm: np.ndarray, n_particles: int | None = None,
                     errors_mm: np.ndarray | None = None, joint_names: list[str] | None = None
                     ) -> Path:
    """One PNG: error per frame and joint (when given), log-likelihood, ESS (where it
    varies: :func:`ess_varies`), spread."""
    plt = _figure()
    show_ess = ess_varies(ess)
    panels = 2 + (errors_mm is not None) + show_ess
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
    if show_ess:
        k += 1
        axes[k].plot(frames, ess)
        if n_particles:
            axes[k].axhline(n_particles, color="grey", lw=0.5)
        axes[k].set_ylabel("ESS")
    axes[k + 1].plot(frames, spread_mm.mean(axis=1))
    axes[k + 1].set_ylabel("joint spread (mm)")
    axes[-1].set_xlabel("frame")
    return _save(figure, plt, path)


def plot_mask_iou(path: str | os.PathLike, frames: np.ndarray, iou: np.ndarray,
                  cameras: list[str], threshold: float, left_out: str | None = None) -> Path:
    """One PNG: the IoU of the tracked silhouette with each camera's mask over the frames
    (gaps where a mask is missing or empty), the left-out camera dashed."""
    plt = _figure()
    figure, axis = plt.subplots(1, 1, figsize=(9, 3.2))
    for c, camera in enumerate(cameras):
        left = camera == left_out
        axis.plot(frames, iou[:, c], lw=2 if left else 1, ls="--" if left else "-",
                  marker="." if len(frames) < 40 else None,
                  label=f"{camera} (left out)" if left else camera)
    axis.axhline(threshold, color="grey", lw=0.5)
    axis.set_ylim(0, 1)
    axis.set_ylabel("mask IoU")
    axis.set_xlabel("frame")
    axis.legend(fontsize=7, ncol=min(len(cameras), 6))
    return _save(figure, plt, path)


def _save(figure, plt, path: str | os.PathLike) -> Path:
    figure.tight_layout()
    path = Path(path)
    with atomic_output(path) as temporary:
        figure.savefig(temporary, format="png", dpi=90)
    plt.close(figure)
    return path
