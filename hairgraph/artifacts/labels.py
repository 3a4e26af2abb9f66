"""The ``Labels`` artifact: the multi-label MRF's label volume on a Field3D grid and its
label table (DESIGN §5): Combine's second output.

On disk a compressed ``.npz``: ``labels`` (Nx, Ny, Nz) int16 (−1: not a site), the grid
(``origin``, ``spacing`` mm, ``dims``) and ``table``, the label table as JSON text.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..errors import DataError
from ..hair.grid import Grid
from . import ArtifactType

__all__ = ["ARTIFACT", "Label", "Labels"]


@dataclass(frozen=True)
class Label:
    """One label of the combination: the example and strand retrieved for a stroke.

    Attributes
    ----------
    example : the example's name in the database (``name__mirror`` for a mirrored one).
    example_index : its index in the database (mirrors after the originals).
    strand : the strand's standard root index.
    stroke : the stroke (0-based) that retrieved it.
    """

    example: str
    example_index: int
    strand: int
    stroke: int


@dataclass(eq=False)
class Labels:
    """The label volume of a combination.

    Attributes
    ----------
    grid : the voxel grid (the Field3D's).
    volume : (Nx, Ny, Nz) int16, index into ``table``; −1 where the voxel is not a site.
    table : the K labels.
    report : the solver's report (energy per cycle, moves accepted, seconds), JSON-able.
    """

    grid: Grid
    volume: np.ndarray
    table: list[Label]
    report: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.volume = np.asarray(self.volume, dtype=np.int16)
        if self.volume.shape != self.grid.shape:
            raise DataError(f"labels: volume {self.volume.shape} does not match the grid "
                            f"{self.grid.shape}")
        if self.volume.size and (self.volume.min() < -1 or self.volume.max() >= len(self.table)):
            raise DataError(f"labels: values outside [-1, {len(self.table)})")


def _write(value: Labels, path: Path, provenance: dict) -> None:
    table = json.dumps({"labels": [vars(label) for label in value.table],
                        "report": value.report}, default=str)
    from ..npz import write_npz

    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        write_npz(f, {"labels": value.volume, "origin": value.grid.origin,
                      "spacing": np.float64(value.grid.spacing), "dims": value.grid.dims,
                      "table": np.array(table)})


def _read(path: Path, overrides: list[Path]) -> Labels:
    with np.load(path) as data:
        doc = json.loads(str(data["table"]))
        grid = Grid(origin=data["origin"], spacing=float(data["spacing"]), dims=data["dims"])
        return Labels(grid=grid, volume=data["labels"],
                      table=[Label(**label) for label in doc["labels"]],
                      report=doc.get("report", {}))


ARTIFACT = ArtifactType(
    "Labels", 1, ".npz", _write, _read,
    doc="the MRF label volume on a Field3D grid (int16, -1 = not a site) and its label "
        "table (example, strand, stroke), .npz")
