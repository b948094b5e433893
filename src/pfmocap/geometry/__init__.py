"""Geometry: batched rotations, camera models and rigs, ray casting, triangulation."""
