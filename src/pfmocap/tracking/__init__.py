"""Tracking: motion models, the particle-filter tracker and automatic initialisation."""

from pfmocap.tracking.tracker import (
    TRACKING_LEVEL,
    Tracker,
    TrackerSettings,
    TrackResult,
    tracking_likelihood,
)

__all__ = ["TRACKING_LEVEL", "TrackResult", "Tracker", "TrackerSettings", "tracking_likelihood"]
