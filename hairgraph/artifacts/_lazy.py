"""Value classes that artifact modules re-export without importing them at module level.

Registering the artifact types must stay cheap (every ``hairgraph`` command builds the
registry, and a fully cached run reads no value at all), but some value classes live in
algorithm modules that pull scipy, numba or OpenCV. A module re-exports such a class with
``__getattr__ = lazy_exports(__name__, {"Camera": "hairgraph.hair.camera"})``: the class is
imported on first attribute access (PEP 562), and ``from hairgraph.artifacts.camera import
Camera`` keeps working.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(module: str, names: dict[str, str]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that imports ``names[attr]`` (a module path) for ``attr``."""

    def __getattr__(attr: str) -> Any:
        source = names.get(attr)
        if source is None:
            raise AttributeError(f"module {module!r} has no attribute {attr!r}")
        return getattr(importlib.import_module(source), attr)

    return __getattr__
