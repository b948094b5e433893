"""Synthetic sessions: real motion capture rendered on a body model through a camera rig."""
