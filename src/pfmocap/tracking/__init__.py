"""Tracking: motion models, the particle-filter tracker and automatic initialisation."""

from pfmocap.likelihood.protocol import TRACKING_LEVEL, tracking_likelihood
from pfmocap.tracking.tracker import Tracker, TrackerSettings, TrackResult

__all__ = ["TRACKING_LEVEL", "TrackResult", "Tracker", "TrackerSettings", "tracking_likelihood"]
