"""Observation models: the batched log-likelihood of poses given one frame's observation."""
