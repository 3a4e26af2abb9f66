"""The editor's preview: the strokes' examples combined on the 8 mm fields (from 16 mm
blocks, as Combine's preview) and grown from every 5th standard root (about 2,000 strands),
in process.

This is the graph's ``Combine {preview: true}`` -> ``Grow {preview: true}`` with the graph's
own Combine and Grow params, on the same inputs: :func:`hairgraph_nodes.combine.common_fields`
and :func:`~hairgraph_nodes.combine.label_strands` gather the labels, the solver is
:func:`hairgraph.hair.combine.combine_fields`, growth :func:`hairgraph.hair.grow.grow_strands`
(with a half-voxel step, 4 mm, instead of Grow's 1 mm: :data:`PREVIEW_STEP_VOXELS`).
What is slow to load stays in memory between strokes: the examples' 8 mm fields, the head's
signed distance field and its interior per common grid.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

#: Growth step of the editor's preview, in voxels of its combined field: half a voxel (4 mm
#: on the 8 mm fields), the most :func:`~hairgraph.hair.grow.grow_strands` advises. Grow's
#: step is 1 mm. On the built-in database's 13-stroke preview, the 4 mm strands lie 1.6 mm
#: (2 mm step: 1.4 mm) from the 1 mm ones (symmetric mean closest-point distance over all
#: samples) and grow in 0.26 s (2 mm: 0.43-0.56 s; 1 mm: 1.6 s).
PREVIEW_STEP_VOXELS = 0.5


@dataclass(eq=False)
class PreviewStrands:
    """Grown preview strands.

    Attributes
    ----------
    points : (R, n, 3) float32, mm, frame H.
    valid : (R,) bool.
    example : (R,) int32, the example of the label at each root (colours).
    seconds : {"combine": s, "grow": s} wall time (grow: the own strands and the grown ones).
    """

    points: np.ndarray
    valid: np.ndarray
    example: np.ndarray
    seconds: dict = field(default_factory=dict)


class _FieldCache:
    """A database whose ``field(i, coarse)`` is read once per example (loaded fields stay in
    memory between strokes) and whose ``strands`` is ``strands`` (the matcher's memoised
    reader); everything else is the database's."""

    def __init__(self, db, strands=None) -> None:
        self._db, self._fields = db, {}
        self.strands = strands or db.strands

    def field(self, i: int, coarse: bool = False):
        if (i, coarse) not in self._fields:
            self._fields[(i, coarse)] = self._db.field(i, coarse=coarse)
        return self._fields[(i, coarse)]

    def __getattr__(self, name):
        return getattr(self._db, name)


class PreviewBuilder:
    """Builds :class:`PreviewStrands` for a retrieval.

    Parameters
    ----------
    ctx : a context with the cache's memo store (the database's head geometry is a shared
        memo piece).
    db : the database.
    combine_params, grow_params : the graph's Combine and Grow params (or the defaults).
    stride : grow every ``stride``-th standard root (Grow's preview stride, 5).
    step_mm : the growth step (default: PREVIEW_STEP_VOXELS of the combined field's voxel).
    strands : ``i -> (X, valid)``, example ``i``'s strands (default ``db.strands``; pass a
        memoised one: a label's strand is read from its example's full strands).
    """

    def __init__(self, ctx, db, combine_params: dict, grow_params: dict, stride: int,
                 step_mm: float | None = None, strands=None) -> None:
        self.db = _FieldCache(db, strands)
        self.head, _, self.sdf = db.standard_geometry(ctx)
        from hairgraph_nodes.combine import Combine, solver_options

        p = {**{d.name: d.default for d in Combine.params}, **combine_params, "preview": True}
        self.solver = solver_options(p, db.manifest["build"])  # Combine {preview: true}'s
        self.fallback_mm = float(p["fallback_mm"])
        from hairgraph_nodes.grow import Grow

        g = {**{d.name: d.default for d in Grow.params}, **grow_params}
        self.samples, self.max_length = int(g["samples"]), float(g["max_length_mm"])
        self.length_limit = str(g["length_limit"])
        self.own_strands = str(g["own_strands"])
        self._lengths: dict[int, np.ndarray] = {}
        self.step_mm = None if step_mm is None else float(step_mm)
        roots = db.roots()
        self.index = np.arange(len(roots.positions))[::stride]
        self.roots, self.normals = roots.positions[self.index], roots.normals[self.index]
        self._inside: dict[tuple, np.ndarray] = {}

    def strand_lengths(self, e: int) -> np.ndarray:
        """Example ``e``'s strand length at every standard root (mm; read once)."""
        from hairgraph.hair.resample import fixed_strand_lengths

        if e not in self._lengths:
            self._lengths[e] = fixed_strand_lengths(*self.db.strands(e))
        return self._lengths[e]

    def head_interior(self, grid) -> np.ndarray:
        from hairgraph.database import head_inside

        key = (tuple(grid.origin.tolist()), float(grid.spacing), tuple(grid.dims.tolist()))
        if key not in self._inside:
            self._inside[key] = head_inside(self.sdf, grid, self.head.vertices)
        return self._inside[key]

    def build(self, retrieval, fallback: int | None = None) -> PreviewStrands:
        """Combine the retrieval's labels at 8 mm (and Combine's fallback label of example
        ``fallback``, at its ``fallback_mm``) and grow the preview strands."""
        from hairgraph.hair.combine import combine_fields
        from hairgraph.hair.field import OrientationField
        from hairgraph_nodes.combine import common_fields, label_strands
        from hairgraph_nodes.grow import (
            LabelledRoots,
            example_length_limits,
            grow_hair,
            root_labels,
        )

        t0 = time.perf_counter()
        extra = [] if fallback is None else [fallback]
        grid, directions, occupancies = common_fields(self.db, retrieval, True, "editor",
                                                      extra=extra)
        strands = label_strands(self.db, retrieval) + [self.fallback_mm] * len(extra)
        result = combine_fields(directions, occupancies, strands, grid,
                                head_inside=self.head_interior(grid), report_energy=False,
                                **self.solver)
        occ = result.occupancy
        combined = OrientationField(grid, result.direction, occ, occ.copy(),
                                    occ.astype(np.float32))
        table = np.array([m.example_index for m in retrieval.matches] + list(extra), np.int64)
        label = root_labels(result.labels, grid, self.roots)  # Grow's rule
        example = (np.full(len(self.roots), -1, np.int32) if label is None
                   else table[label].astype(np.int32))
        limit = self.max_length
        if self.length_limit == "examples":
            limit = example_length_limits(self.strand_lengths, example, self.index,
                                          self.max_length)
        t1 = time.perf_counter()
        owners = LabelledRoots(result.labels, grid, table, self.db.strands, example,
                               self.index)
        grown = grow_hair(combined, self.roots, self.normals, limit, samples=self.samples,
                          sdf=self.sdf.sample,
                          step_mm=self.step_mm or PREVIEW_STEP_VOXELS * grid.spacing,
                          own_strands=self.own_strands, owners=owners)[0]
        return PreviewStrands(grown.points, grown.valid, example,
                              {"combine": t1 - t0, "grow": time.perf_counter() - t1})
