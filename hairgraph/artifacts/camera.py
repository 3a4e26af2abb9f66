"""The ``Camera`` artifact: the photo's camera as a USD layer (``/Camera``) plus a JSON of
K, R, t, the image size and the head it was posed on (beside it as ``<name>.json``).

The value is a :class:`hairgraph.hair.camera.Camera` (weak perspective or pinhole).
Version 2 records the head (``head``: digest and name, see :mod:`hairgraph.hair.head_id`);
version 1 files, without it, read as cameras on the built-in standard head.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from ..atomic import atomic_write_text
from . import ArtifactType, ReviewPart
from ._lazy import lazy_exports

if TYPE_CHECKING:
    from ..hair.camera import Camera

#: Camera is imported on first use (registering the type must not import its module).
__getattr__ = lazy_exports(__name__, {"Camera": "hairgraph.hair.camera"})

__all__ = ["ARTIFACT", "Camera"]


def _write(value: Camera, path: Path, provenance: dict) -> None:
    from ..usd_io import write_camera

    description = value.to_dict()
    write_camera(path, value.usd_camera_params(), description, provenance)
    atomic_write_text(path.with_suffix(".json"), json.dumps(description, indent=1))


def _read(path: Path, overrides: list[Path]) -> Camera:
    from ..hair.camera import camera_from_dict
    from ..usd_io import read_camera_json

    return camera_from_dict(read_camera_json(path), source=str(path))


def _review(path: Path) -> ReviewPart:
    return ReviewPart("camera", path)


ARTIFACT = ArtifactType(
    "Camera", 2, ".usda", _write, _read, review=_review,
    doc="the photo's camera: USD layer with /Camera, plus <name>.json (K, R, t, image size, "
        "the head it was posed on)")
