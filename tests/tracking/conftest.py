"""Fixtures shared by the tracking tests."""

import pytest

from pfmocap.body import load_body_model
from pfmocap.likelihood.silhouette_edge import SilhouetteEdgeLikelihood


@pytest.fixture(scope="module")
def setup(synthetic_session):
    """A short clean session (10 frames of CMU 131_01 at 30 Hz), the pca model and the
    silhouette+edge likelihood of the true shape."""
    session = synthetic_session(frames=slice(0, 40), fps=30, noise="clean", seed=1,
                                shape_seed=5)
    model = load_body_model("pca")
    likelihood = SilhouetteEdgeLikelihood(model, session.truth["shape"], session.cameras)
    return session, model, likelihood

