"""Synthetic sessions: real motion capture rendered on a body model through a camera rig,
with exact ground truth, and calibration boards rendered for the calibration's tests."""

from pfmocap._faces import lazy_face

__all__, __getattr__, __dir__ = lazy_face(__name__, {
    "generate": ("synthesise",),
    "noise": ("PRESETS", "NoisePreset"),
})
