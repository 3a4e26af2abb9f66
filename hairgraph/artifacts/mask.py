"""The ``Mask`` artifact: a binary image mask, (H, W) bool, stored as PNG 0/255."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import ArtifactType


def _write(value: np.ndarray, path: Path, provenance: dict) -> None:
    from ..image_io import write_png

    write_png(path, np.asarray(value, dtype=bool))


def _read(path: Path, overrides: list[Path]) -> np.ndarray:
    from ..image_io import read_mask

    return read_mask(path)


ARTIFACT = ArtifactType("Mask", 1, ".png", _write, _read,
                        doc="a binary image mask, (H, W) bool (PNG, 0/255)")
