"""Body models: the articulated skeleton and the shape of its surface."""

from __future__ import annotations

import os

from pfmocap.body.model import BodyModel
from pfmocap.errors import InputError

MODELS = ("pca", "needle", "bodytrack")


def load_body_model(name: str = "pca", path: str | os.PathLike | None = None) -> BodyModel:
    """A body model by name: "pca" (the default, data-driven), "needle" (needles fitted
    to the pca model's mean adult) or "bodytrack" (needs ``path``, a
    BodyShapeParameters.txt)."""
    if name == "pca":
        from pfmocap.body.pca import PcaBodyModel

        return PcaBodyModel()
    if name == "needle":
        from pfmocap.body.pca import default_needle_model

        return default_needle_model()
    if name == "bodytrack":
        if path is None:
            raise InputError("the bodytrack model needs path= to a BodyShapeParameters.txt")
        from pfmocap.body.primitive import PrimitiveBodyModel

        return PrimitiveBodyModel.from_file(path)
    raise InputError(f"unknown body model {name!r}; available: {', '.join(MODELS)}")


__all__ = ["BodyModel", "load_body_model"]
