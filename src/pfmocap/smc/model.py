"""The state-space model interface that every filter in :mod:`pfmocap.smc` runs on."""

from __future__ import annotations

from typing import Any

import numpy as np

from pfmocap.errors import ModelError


class StateSpaceModel:
    """A hidden Markov model: x₀ ~ p(x₀), xₜ ~ p(xₜ | xₜ₋₁), yₜ ~ p(yₜ | xₜ).

    Subclass it and implement :meth:`initial`, :meth:`transition` and
    :meth:`log_likelihood`, vectorised over particles (arrays ``(n, d)``).
    Optionally give an importance proposal π(xₜ | xₜ₋₁, yₜ) with
    :meth:`proposal` and :meth:`log_proposal`; a proposal needs
    :meth:`log_transition` too, which smoothing also uses. ``t`` counts
    observations from 0; transitions happen for t ≥ 1.
    """

    def initial(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw n particles (n, d) from the prior p(x₀)."""
        raise NotImplementedError(f"{type(self).__name__} must implement initial(rng, n)")

    def transition(self, rng: np.random.Generator, t: int, x_prev: np.ndarray) -> np.ndarray:
        """Draw xₜ (n, d) from p(xₜ | xₜ₋₁ = x_prev)."""
        raise NotImplementedError(
            f"{type(self).__name__} must implement transition(rng, t, x_prev)")

    def log_likelihood(self, t: int, x: np.ndarray, y: Any) -> np.ndarray:
        """log p(yₜ | xₜ = x) for each particle, shape (n,)."""
        raise NotImplementedError(
            f"{type(self).__name__} must implement log_likelihood(t, x, y)")

    def proposal(self, rng: np.random.Generator, t: int, x_prev: np.ndarray,
                 y: Any) -> np.ndarray:
        """Draw xₜ (n, d) from an importance proposal π(xₜ | xₜ₋₁, yₜ)."""
        raise NotImplementedError(f"{type(self).__name__} has no proposal")

    def log_proposal(self, t: int, x: np.ndarray, x_prev: np.ndarray, y: Any) -> np.ndarray:
        """log π(xₜ = x | xₜ₋₁ = x_prev, yₜ), shape (n,)."""
        raise NotImplementedError(f"{type(self).__name__} has no log_proposal")

    def log_transition(self, t: int, x: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
        """log p(xₜ = x | xₜ₋₁ = x_prev) for paired rows, shape (n,)."""
        raise NotImplementedError(
            f"{type(self).__name__} must implement log_transition(t, x, x_prev) "
            "for a proposal or for smoothing")


def overrides(model: StateSpaceModel, name: str) -> bool:
    """Whether ``model``'s class implements method ``name`` itself."""
    return getattr(type(model), name, None) is not getattr(StateSpaceModel, name)


def has_proposal(model: StateSpaceModel) -> bool:
    """Whether the model brings its own importance proposal."""
    return overrides(model, "proposal")


def check_proposal_methods(model: StateSpaceModel) -> None:
    """Raise if a model with a proposal lacks the densities its weights need."""
    missing = [name for name in ("log_proposal", "log_transition") if not overrides(model, name)]
    if missing:
        raise ModelError(
            f"{type(model).__name__} defines proposal() but not {' and '.join(missing)}(); "
            "the importance weight p(y|x) p(x|x') / π(x|x', y) needs both"
        )


def _where(t: int | str) -> str:
    return t if isinstance(t, str) else f"t = {t}"


def checked_particles(x: Any, n: int, method: str, t: int | str,
                      d: int | None = None) -> np.ndarray:
    """``x`` as a float64 array (n, d), or a ModelError naming ``method`` and step ``t``."""
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim == 1 and d in (None, 1) and arr.shape[0] == n:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] != n or (d is not None and arr.shape[1] != d):
        want = f"({n}, {d if d is not None else 'd'})"
        raise ModelError(f"{method} returned shape {arr.shape} at {_where(t)}, expected {want}")
    return arr


def checked_log_density(v: Any, n: int, method: str, t: int | str) -> np.ndarray:
    """``v`` as a float64 array (n,) without NaN, or a ModelError naming ``method``."""
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (n,):
        arr = arr.reshape(-1) if arr.size == n else arr
    if arr.shape != (n,):
        raise ModelError(f"{method} returned shape {np.shape(v)} at {_where(t)}, expected ({n},)")
    if np.isnan(arr).any():
        raise ModelError(
            f"{method} returned NaN for {int(np.isnan(arr).sum())} of {n} particles at {_where(t)}")
    return arr
