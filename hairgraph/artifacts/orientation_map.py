"""The ``OrientationMap`` artifact: the photo's 2D orientation map as OpenEXR channels
``theta`` (rad, [0, pi) from +u toward +v), ``confidence`` ([0, 1]) and ``mask``.

The value is :class:`hairgraph.hair.orientation2d.OrientationMap`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from . import ArtifactType
from ._lazy import lazy_exports

if TYPE_CHECKING:
    from ..hair.orientation2d import OrientationMap

#: OrientationMap is imported on first use (registering the type must not import its module).
__getattr__ = lazy_exports(__name__, {"OrientationMap": "hairgraph.hair.orientation2d"})

__all__ = ["ARTIFACT", "OrientationMap"]


def _write(value: OrientationMap, path: Path, provenance: dict) -> None:
    from ..image_io import write_exr

    write_exr(path, {"theta": value.theta, "confidence": value.confidence,
                     "mask": value.mask.astype("float32")})


def _read(path: Path, overrides: list[Path]) -> OrientationMap:
    from ..hair.orientation2d import OrientationMap
    from ..image_io import read_exr_channels

    ch = read_exr_channels(path)
    return OrientationMap(theta=ch["theta"], confidence=ch["confidence"], mask=ch["mask"] > 0.5)


ARTIFACT = ArtifactType(
    "OrientationMap", 1, ".exr", _write, _read,
    doc="2D orientation map: EXR channels theta (rad, [0, pi) from +u toward +v), "
        "confidence ([0, 1]) and mask")
