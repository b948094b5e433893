"""Geometry: batched rotations and (later) camera models."""
