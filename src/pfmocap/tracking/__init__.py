"""Tracking: motion models, the particle-filter tracker (on :mod:`pfmocap.smc`'s model
interface, its outputs by collectors) and automatic initialisation."""

from pfmocap.likelihood.protocol import TRACKING_LEVEL, tracking_likelihood
from pfmocap.tracking.collectors import Collector, TrackedFrame
from pfmocap.tracking.tracker import STEPS, Tracker, TrackerSettings, TrackResult

__all__ = ["STEPS", "TRACKING_LEVEL", "Collector", "TrackResult", "TrackedFrame", "Tracker",
           "TrackerSettings", "tracking_likelihood"]
