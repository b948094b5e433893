"""Tracking: motion models, the particle-filter tracker, and (later) automatic initialisation."""

from pfmocap.tracking.tracker import Tracker, TrackerSettings, TrackResult

__all__ = ["TrackResult", "Tracker", "TrackerSettings"]
