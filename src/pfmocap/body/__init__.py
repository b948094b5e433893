"""Body models: the articulated skeleton and the shape of its surface."""

from __future__ import annotations

import os

from pfmocap.body.model import BodyModel
from pfmocap.errors import InputError

MODELS = ("bodytrack",)


def load_body_model(name: str, path: str | os.PathLike | None = None) -> BodyModel:
    """A body model by name: "bodytrack" (needs ``path``, a BodyShapeParameters.txt).

    The data-driven "pca" and the needle-based "needle" models are not built yet.
    """
    if name == "bodytrack":
        if path is None:
            raise InputError("the bodytrack model needs path= to a BodyShapeParameters.txt")
        from pfmocap.body.primitive import PrimitiveBodyModel

        return PrimitiveBodyModel.from_file(path)
    raise InputError(f"unknown body model {name!r}; available: {', '.join(MODELS)} "
                     "(the 'pca' and 'needle' models are not built yet)")


__all__ = ["BodyModel", "load_body_model"]
