"""Tracking proxies: cheap surfaces whose silhouettes agree with each model's full surface."""

import numpy as np
import pytest

from pfmocap.body import load_body_model
from tests.body.silhouettes import poses, silhouette_agreement


@pytest.mark.parametrize("name", ["pca", "needle"])
def test_proxy_silhouettes_agree_with_the_full_surface(name):
    model = load_body_model(name)
    proxy = model.tracking_proxy()
    rng = np.random.default_rng(5)
    shapes = [model.default_shape(), model.shape_prior.sample(rng, 1)[0]]
    for beta in shapes:
        states = poses(model.skeleton.layout)
        full, cheap = model.vertices(beta, states), proxy.vertices(beta, states)
        for a, b in zip(full, cheap, strict=True):
            iou = silhouette_agreement(a, model.faces, b, proxy.faces)
            assert min(iou) >= 0.97, iou
    assert len(proxy.faces) <= len(model.faces) / 2


def test_pca_proxy_is_a_subset_of_the_surface():
    model = load_body_model("pca")
    proxy = model.tracking_proxy()
    beta = model.shape_prior.sample(np.random.default_rng(1), 1)[0]
    states = poses(model.skeleton.layout)
    np.testing.assert_allclose(proxy.vertices(beta, states),
                               model.vertices(beta, states)[:, model.proxy_vertices], atol=1e-12)
    assert len(proxy.faces) <= 3000


def test_the_primitive_model_is_its_own_proxy(shared_data):
    model = load_body_model("bodytrack", shared_data / "bodytrack" / "sequenceB_1" /
                            "BodyShapeParameters.txt")
    assert model.tracking_proxy() is model and len(model.faces) <= 2000
