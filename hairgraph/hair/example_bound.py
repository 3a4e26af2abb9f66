"""A lower bound of each example's Eq. 2 distance to a stroke, from distance fields of the
example's projected samples (ALGORITHMS §3.4).

For a stroke U = {u_i} (m, 2) px and an example E (a group of projected strands),

    D(U, E) = min_{S in E} sum_i min_{s in S} ||u_i - s||  >=  sum_i min_{s in E} ||u_i - s||,

since every strand of E is among E's samples. The right side needs, per example, only the
distance from each stroke point to the example's nearest sample: a distance field of the
example's samples, rasterised once per photo, looked up per stroke point.

The raster (:class:`ExampleBound`) covers a box B of cells of ``cell`` px; ``dist[g, r, c]``
is the Euclidean distance, in whole cells (floored, at most 255), from cell (r, c) to the
nearest cell holding a sample of group g (OpenCV's exact distance transform). Points outside
B are clipped to it, which is exact for a bound: clipping to a convex box never lengthens a
distance. A point and a sample lie within half a cell diagonal of their cells' centres, so

    ||u_i - s|| >= cell * (dist[g, cell(u_i)] - sqrt 2)   for every sample s of g.

The bound is loose by about 2 cells a point; it pays where a stroke runs far from most
examples (a long stroke across the hair): with the best examples' D / m around 15-20 px,
half to three quarters of the examples are farther than that from the stroke altogether,
and the search skips their strands without reading their samples.

Memory: G x rows x cols bytes; the box is rasterised in cells of :data:`CELL_PX` unless that
would pass :data:`MAX_BYTES` (164 examples over a 768 x 768 photo: 9 MB, built in 0.2-0.4 s).
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import cv2
import numpy as np

#: Cell size (px) of the fields: twice the sample grid's. At 2 px the bound rules out about as
#: many examples (on the editor benchmark's strokes) and takes 4 times the memory and 2-3
#: times the time to build.
CELL_PX = 4.0
#: Largest raster (bytes, all examples together); the cell is grown to stay under it.
MAX_BYTES = 1 << 26
#: Largest stored distance (cells): uint8.
_FAR = 255
#: Relative shrink of the bound (float rounding can never make it exceed what it bounds).
_SHRINK = 1.0 - 1e-5


@dataclass(eq=False)
class ExampleBound:
    """Per-example distance fields of projected samples (see the module docstring).

    Attributes
    ----------
    dist : (G, rows, cols) uint8, cells: distance to the group's nearest occupied cell.
    x0, y0 : px, the box's corner; ``cell`` : px, the cell size.
    """

    dist: np.ndarray
    x0: float
    y0: float
    cell: float

    @classmethod
    def build(cls, uv: np.ndarray, ok: np.ndarray, block: int, x0: float, y0: float,
              width: float, height: float, cell: float = CELL_PX) -> ExampleBound:
        """The fields of G = N / ``block`` groups of projected strands ``uv`` (N, n, 2) px
        (group-major, ``block`` strands a group); strands not ``ok`` (N,) are left out
        (their samples need not be finite). The box: corner (x0, y0), ``width`` x
        ``height`` px, cells of ``cell`` px, grown to keep the fields under MAX_BYTES."""
        groups = len(ok) // block
        area = max(float(width) * float(height), 1.0)
        cell = max(float(cell), float(np.sqrt(area * max(groups, 1) / MAX_BYTES)))
        cols = max(1, int(np.ceil(width / cell)))
        rows = max(1, int(np.ceil(height / cell)))
        dist = np.full((groups, rows, cols), _FAR, dtype=np.uint8)
        bound = cls(dist, float(x0), float(y0), cell)

        def field(g: int) -> None:
            strands = np.flatnonzero(ok[g * block:(g + 1) * block]) + g * block
            if not len(strands):
                return  # no sample: every distance stays "far" (no usable strand to bound)
            r, c = bound._cells(uv[strands].reshape(-1, 2))
            free = np.ones((rows, cols), dtype=np.uint8)
            free[r, c] = 0
            d = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
            np.minimum(np.floor(d, out=d), _FAR, out=d)
            dist[g] = d

        with ThreadPoolExecutor(max_workers=2) as pool:  # OpenCV and numpy release the GIL
            list(pool.map(field, range(groups)))
        return bound

    def _cells(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of the cell of each point (k, 2) px, clipped to the box."""
        rows, cols = self.dist.shape[1:]
        p = np.asarray(points, dtype=np.float64)
        c = np.clip(np.floor((p[:, 0] - self.x0) / self.cell), 0, cols - 1).astype(np.int64)
        r = np.clip(np.floor((p[:, 1] - self.y0) / self.cell), 0, rows - 1).astype(np.int64)
        return r, c

    def lower_bounds(self, points: np.ndarray) -> np.ndarray:
        """(G,) float64 px: per group, a lower bound of ``sum_i min_{s in group} ||u_i - s||``
        over the points u_i (k, 2) px, hence of the group's Eq. 1 (and §3.3) distance."""
        r, c = self._cells(points)
        cells = self.dist[:, r, c].astype(np.float64)  # (G, k)
        per_point = np.maximum(cells - np.sqrt(2.0), 0.0) * self.cell
        return per_point.sum(axis=1) * _SHRINK
