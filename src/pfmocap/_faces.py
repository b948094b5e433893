"""A sub-package's face: the public nouns it names, imported from their rooms when first
used (PEP 562), so that naming them costs no import and makes no import circle."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable


def lazy_face(package: str, rooms: dict[str, tuple[str, ...]]
              ) -> tuple[list[str], Callable[[str], object], Callable[[], list[str]]]:
    """``__all__``, ``__getattr__`` and ``__dir__`` for ``package`` whose public nouns live
    in its modules ``rooms`` (module → the names it holds)."""
    where = {name: module for module, names in rooms.items() for name in names}

    def __getattr__(name: str) -> object:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)  # found once, then an attribute
        return value

    def __dir__() -> list[str]:
        return sorted(set(where) | set(vars(sys.modules[package])))

    return sorted(where), __getattr__, __dir__
