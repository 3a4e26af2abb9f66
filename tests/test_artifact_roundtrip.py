"""Every artifact type writes a value and reads back the same value (the new Field3D, Labels
and Retrieval, and the Strokes and Image of the photo stage)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hairgraph.artifacts import artifact_type
from hairgraph.artifacts.labels import Label, Labels
from hairgraph.artifacts.retrieval import Candidate, Retrieval, StrokeMatch
from hairgraph.artifacts.strokes import Strokes
from hairgraph.errors import DataError
from hairgraph.hair.field import OrientationField, normalize
from hairgraph.hair.grid import Grid

PROVENANCE = {"node": "n", "type": "T", "version": 1}


def roundtrip(name: str, value, tmp_path):
    kind = artifact_type(name)
    path = tmp_path / f"out{kind.suffix}"
    kind.write(value, path, PROVENANCE)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]
    return kind.read(path, [])


def test_field3d(tmp_path):
    rng = np.random.default_rng(0)
    grid = Grid(origin=[-10.0, 0.0, 5.0], spacing=2.0, dims=[6, 5, 4])
    occ = np.zeros(grid.shape, bool)
    occ[1:5, 1:4, 1:3] = True
    direction = normalize(rng.normal(size=grid.shape + (3,)).astype(np.float32))
    direction[~occ] = 0.0
    field = OrientationField(grid, direction, occ, occ.copy(),
                             np.where(occ, 0.5, 0.0).astype(np.float32))
    back = roundtrip("Field3D", field, tmp_path)
    assert back.grid == grid and np.array_equal(back.occupancy, occ)
    cos = (back.direction[occ] * direction[occ]).sum(-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.6  # int8 quantisation


def test_labels(tmp_path):
    grid = Grid(origin=[0.0, 0.0, 0.0], spacing=8.0, dims=[3, 3, 2])
    volume = np.full(grid.shape, -1, np.int16)
    volume[0] = 0
    volume[1:] = 1
    volume[2, 2, 1] = -1
    table = [Label("bob_chin", 3, 1234, 0), Label("afro__mirror", 90, 55, 1)]
    back = roundtrip("Labels", Labels(grid, volume, table, {"energy": [10.0, 8.5]}), tmp_path)
    assert back.grid == grid and np.array_equal(back.volume, volume)
    assert back.table == table and back.report == {"energy": [10.0, 8.5]}
    with pytest.raises(DataError, match="outside"):
        Labels(grid, np.full(grid.shape, 2), table)


def test_retrieval(tmp_path):
    match = StrokeMatch(stroke=0, example="bob_chin__mirror", example_index=85, mirrored=True,
                        strand=4321, distance_px=120.5, mean_distance_px=3.77, pinned=False,
                        candidates=[Candidate("lob_wavy", 12, 99, 130.0)])
    value = Retrieval([match, StrokeMatch(1, "afro", 2, False, 7, 50.0, 1.5, True)])
    assert roundtrip("Retrieval", value, tmp_path) == value


def test_strokes(tmp_path):
    value = Strokes([np.array([[1.0, 2.0], [30.5, 40.25]]), np.array([[5, 5], [6, 9], [7, 20]])],
                    (640, 480))
    back = roundtrip("Strokes", value, tmp_path)
    assert back.image_size == (640, 480) and len(back) == 2 and not back.proposed
    (tmp_path / "p").mkdir()
    assert roundtrip("Strokes", replace(value, proposed=True), tmp_path / "p").proposed
    for a, b in zip(back.strokes, value.strokes, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-3)
    with pytest.raises(DataError, match="2 finite points"):
        Strokes([np.array([[1.0, 2.0]])], (10, 10))
