"""The tracker at each camera's own scale: its refinement keeps the likelihood's extra
pyramid levels, and a result records them with the level."""

import numpy as np

from pfmocap.body import load_body_model
from pfmocap.tracking import Tracker, TrackerSettings, tracking_likelihood
from tests.likelihood.test_resolution import scaled


def test_the_refinement_keeps_the_extra_levels_and_the_result_records_them(synthetic_session):
    session = synthetic_session(frames=slice(0, 3), fps=30, noise="clean", seed=1,
                                shape_seed=5)
    model = load_body_model("pca")
    shape = session.truth["shape"]
    sharper = Tracker(model, shape, tracking_likelihood(model, shape,
                                                         scaled(session.cameras, 2)))
    assert sharper.likelihood.settings.camera_levels(4) == (3, 3, 3, 3)  # level 2, + 1
    assert sharper.fine_likelihood.settings.camera_levels(4) == (2, 2, 2, 2)
    tracker = Tracker(model, shape, tracking_likelihood(model, shape, session.cameras),
                      TrackerSettings(n_particles=20, n_layers=1, coupling_layers=0,
                                      refine_evaluations=0, recover_arms=False))
    result = tracker.track(session, session.truth["states"][0], range(1), progress=False)
    recorded = result.settings["likelihood"]
    assert recorded["level"] == 2 and recorded["extra_levels"] == (0, 0, 0, 0)
    assert np.isfinite(result.log_likelihood).all()
