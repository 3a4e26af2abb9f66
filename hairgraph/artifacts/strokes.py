"""The ``Strokes`` artifact: the user's strokes over the photo, root to tip, in pixels.

On disk: JSON ``{"image": {"width", "height"}, "strokes": [{"points": [[u, v], ...]}]}``,
the same form the Strokes node reads, with ``"proposed": true`` when no person drew them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic import atomic_write_text
from ..errors import DataError
from . import ArtifactType
from ._files import read_json_document

__all__ = ["ARTIFACT", "Strokes"]


@dataclass(frozen=True)
class Strokes:
    """Strokes drawn over a photo.

    Attributes
    ----------
    strokes : list of (N_k, 2) float32 arrays, photo pixels (u right, v down), root first;
        every stroke has at least 2 points, all finite.
    image_size : (width, height) of the photo they were drawn on, px.
    proposed : True when the strokes were proposed from the photo (``Strokes {method: auto}``)
        rather than drawn or traced: Retrieve then drops a stroke no example comes near
        instead of refusing the cook.
    """

    strokes: list[np.ndarray]
    image_size: tuple[int, int]
    proposed: bool = False

    def __post_init__(self) -> None:
        width, height = (int(v) for v in self.image_size)
        if width < 1 or height < 1:
            raise DataError(f"strokes: image size {width}x{height} is not positive")
        arrays = [np.ascontiguousarray(s, dtype=np.float32).reshape(-1, 2)
                  for s in self.strokes]
        for k, s in enumerate(arrays, start=1):
            if len(s) < 2 or not np.isfinite(s).all():
                raise DataError(f"stroke {k}: needs at least 2 finite points")
        object.__setattr__(self, "strokes", arrays)
        object.__setattr__(self, "image_size", (width, height))

    def __len__(self) -> int:
        return len(self.strokes)


def _write(value: Strokes, path: Path, provenance: dict) -> None:
    """One stroke a line, points compact: indented JSON of 10^6 points costs seconds."""
    width, height = value.image_size
    strokes = ",\n".join(
        '  {"points": ' + json.dumps(np.round(s.astype(np.float64), 3).tolist(),
                                     separators=(",", ":")) + "}"
        for s in value.strokes)
    head = json.dumps({"image": {"width": width, "height": height},
                       **({"proposed": True} if value.proposed else {})})[:-1]
    tail = json.dumps({"hairgraph": provenance}, default=str)[1:]
    atomic_write_text(path, f'{head},\n "strokes": [\n{strokes}\n ],\n {tail}\n')


def _read(path: Path, overrides: list[Path]) -> Strokes:
    doc = read_json_document(path)
    return Strokes(strokes=[np.asarray(s["points"], dtype=np.float32) for s in doc["strokes"]],
                   image_size=(doc["image"]["width"], doc["image"]["height"]),
                   proposed=bool(doc.get("proposed", False)))


ARTIFACT = ArtifactType(
    "Strokes", 1, ".json", _write, _read,
    doc="user strokes root to tip in pixels: {image: {width, height}, strokes: [{points}]}")
