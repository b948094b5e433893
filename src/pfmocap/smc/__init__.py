"""Sequential Monte Carlo: particle filters, annealing, smoothing and exact references.

Knows nothing of bodies or images: a model is a :class:`StateSpaceModel`
whose methods work on batches of particles ``(N, d)``.
"""

from pfmocap.smc.annealing import AnnealedParticleFilter, AnnealingResult, anneal
from pfmocap.smc.filter import FilterResult, FilterStep, ParticleFilter
from pfmocap.smc.kalman import ExtendedKalmanFilter, KalmanFilter, KalmanResult
from pfmocap.smc.model import StateSpaceModel
from pfmocap.smc.resampling import SCHEMES, resample
from pfmocap.smc.smoothing import SmoothingResult, backward_smoothing
from pfmocap.smc.weights import Weights, effective_sample_size

__all__ = [
    "SCHEMES",
    "AnnealedParticleFilter",
    "AnnealingResult",
    "ExtendedKalmanFilter",
    "FilterResult",
    "FilterStep",
    "KalmanFilter",
    "KalmanResult",
    "ParticleFilter",
    "SmoothingResult",
    "StateSpaceModel",
    "Weights",
    "anneal",
    "backward_smoothing",
    "effective_sample_size",
    "resample",
]
