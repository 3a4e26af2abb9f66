"""The Strands artifact: a set of hair strands as flat numpy arrays (frame H, millimetres).

This is the main currency between nodes. It mirrors a USD ``BasisCurves`` prim (DESIGN §6):
``points`` and ``widths`` are per vertex, ``counts`` gives the vertices of each curve, and
``primvars`` holds per-curve (``uniform``) data such as ``exampleId``, ``rootIndex`` and
``clusterId``. The algorithms in :mod:`hairgraph.hair` mostly work on the fixed-size layout
``(S, n, 3)``; :meth:`Strands.from_fixed` and :meth:`Strands.to_fixed` convert.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Per-curve primvars that hairgraph knows by name (stored as ``primvars:hairgraph:<name>``).
KNOWN_PRIMVARS = ("exampleId", "rootIndex", "clusterId")


@dataclass
class Strands:
    """Hair strands, root first.

    Attributes
    ----------
    points : (P, 3) float32, mm, frame H.
    counts : (S,) int32, vertices per strand; every count >= 2 and ``counts.sum() == P``.
    widths : (P,) float32 diameters in mm, or None (a root-to-tip taper is written then).
    primvars : per-curve arrays keyed by name, each with first dimension S:
        ``exampleId`` (S,) int32, ``rootIndex`` (S,) int32, ``clusterId`` (S,) int32,
        ``displayColor`` (S, 3) float32 in [0, 1]; other names are kept as extra primvars.
    metadata : JSON-serialisable dict carried into the layer's ``customLayerData``
        (e.g. a procedural style's parameters and seed).
    guides : optional guide curves (e.g. cluster centres), written to ``/Hair/Guides``.
    purpose : USD purpose of the curves (None: default, rendered; ``"guide"``: a layer of
        guide curves, e.g. HelixFit's fitted cluster centres).
    """

    points: np.ndarray
    counts: np.ndarray
    widths: np.ndarray | None = None
    primvars: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)
    guides: Strands | None = None
    purpose: str | None = None

    def __post_init__(self) -> None:
        self.points = np.ascontiguousarray(self.points, dtype=np.float32).reshape(-1, 3)
        self.counts = np.ascontiguousarray(self.counts, dtype=np.int32).reshape(-1)
        if self.widths is not None:
            self.widths = np.ascontiguousarray(self.widths, dtype=np.float32).reshape(-1)

    @property
    def num_strands(self) -> int:
        return int(self.counts.shape[0])

    @property
    def num_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def offsets(self) -> np.ndarray:
        """(S + 1,) int64 start index of each strand in ``points`` (CSR layout)."""
        out = np.zeros(self.num_strands + 1, dtype=np.int64)
        np.cumsum(self.counts, out=out[1:])
        return out

    def is_fixed(self) -> bool:
        """True when every strand has the same number of vertices."""
        return self.num_strands > 0 and bool(np.all(self.counts == self.counts[0]))

    def fixed_points(self) -> np.ndarray:
        """(S, n, 3) float32 view of ``points``; raises ValueError unless :meth:`is_fixed`."""
        if not self.is_fixed():
            raise ValueError("strands have different vertex counts; resample them first")
        return self.points.reshape(self.num_strands, int(self.counts[0]), 3)

    def strand(self, i: int) -> np.ndarray:
        """(counts[i], 3) points of strand i."""
        off = self.offsets
        return self.points[off[i] : off[i + 1]]

    @classmethod
    def from_fixed(
        cls,
        points: np.ndarray,
        valid: np.ndarray | None = None,
        primvars: dict[str, np.ndarray] | None = None,
        **kwargs,
    ) -> Strands:
        """Build from the fixed layout ``points (S, n, 3)`` keeping only ``valid (S,)`` strands.

        Per-curve ``primvars`` are given for all S strands and filtered the same way. When
        ``valid`` is given and no ``rootIndex`` primvar is, strand i's root index is i, so
        :meth:`to_fixed` can put every strand back at its root.
        """
        points = np.asarray(points, dtype=np.float32)
        s, n = points.shape[:2]
        primvars = dict(primvars or {})
        if valid is None:
            valid = np.ones(s, dtype=bool)
        else:
            valid = np.asarray(valid, dtype=bool)
            primvars.setdefault("rootIndex", np.arange(s, dtype=np.int32))
        kept = {k: np.asarray(v)[valid] for k, v in primvars.items()}
        widths = kwargs.pop("widths", None)
        if widths is not None:
            widths = np.asarray(widths, dtype=np.float32).reshape(s, n)[valid].reshape(-1)
        return cls(
            points=points[valid].reshape(-1, 3),
            counts=np.full(int(valid.sum()), n, dtype=np.int32),
            widths=widths,
            primvars=kept,
            **kwargs,
        )

    def to_fixed(self, num_roots: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Scatter strands back to their roots: ``(X (R, n, 3) float32, valid (R,) bool)``.

        Uses the ``rootIndex`` primvar when present (R = ``num_roots`` or max index + 1);
        otherwise strand i goes to slot i. Strands must share one vertex count.
        """
        x = self.fixed_points()
        roots = self.primvars.get("rootIndex")
        if roots is None:
            roots = np.arange(self.num_strands)
        roots = np.asarray(roots, dtype=np.int64)
        r = int(num_roots if num_roots is not None else (roots.max() + 1 if roots.size else 0))
        out = np.zeros((r, x.shape[1], 3), dtype=np.float32)
        valid = np.zeros(r, dtype=bool)
        out[roots] = x
        valid[roots] = True
        return out, valid

    def subset(self, index: np.ndarray) -> Strands:
        """The strands selected by ``index`` (int array or (S,) bool mask), in that order."""
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        off = self.offsets
        starts, counts = off[index], self.counts[index]
        vert = (np.repeat(starts - np.cumsum(counts) + counts, counts)
                + np.arange(int(counts.sum())))
        return Strands(
            points=self.points[vert],
            counts=counts,
            widths=None if self.widths is None else self.widths[vert],
            primvars={k: np.asarray(v)[index] for k, v in self.primvars.items()},
            metadata=dict(self.metadata),
            guides=self.guides,
            purpose=self.purpose,
        )

    def validate(self) -> list[str]:
        """Problems with the arrays' shapes and values, as sentences (empty when sound)."""
        problems = []
        if self.counts.size and self.counts.min() < 2:
            problems.append(f"{int((self.counts < 2).sum())} strands have fewer than 2 points")
        if int(self.counts.sum()) != self.num_points:
            problems.append(
                f"curve vertex counts sum to {int(self.counts.sum())} "
                f"but there are {self.num_points} points"
            )
        if not np.isfinite(self.points).all():
            problems.append("points contain NaN or infinite values")
        if self.widths is not None and self.widths.shape[0] != self.num_points:
            problems.append(
                f"widths has {self.widths.shape[0]} values for {self.num_points} points"
            )
        for name, values in self.primvars.items():
            if np.asarray(values).shape[:1] != (self.num_strands,):
                problems.append(f"primvar {name} has {len(values)} values "
                                f"for {self.num_strands} strands")
        return problems
