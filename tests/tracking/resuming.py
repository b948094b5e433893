"""A run of the tracker killed mid-way and resumed from its checkpoint."""

import pytest


def stopped_then_resumed(tracker, session, start, frames, stop_after: int, checkpoint):
    """Track ``frames`` from ``start`` saving a checkpoint every frame, killed after
    ``stop_after`` frames; then the result of resuming from the checkpoint."""
    from pfmocap.tracking.tracker import TrackState

    class Stop(Exception):
        pass

    def save_then_stop(state):
        state.save(checkpoint)
        if state.done == stop_after:
            raise Stop

    with pytest.raises(Stop):
        tracker.track(session, start, frames=frames, progress=False, on_frame=save_then_stop)
    return tracker.track(session, frames=frames, progress=False,
                         resume=TrackState.load(checkpoint))
