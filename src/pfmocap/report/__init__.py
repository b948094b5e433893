"""Pictures of a result: overlays of the tracked model on the cameras, and plots."""
