"""Compiled closest-segment searches along polylines, windowed in normalised arc length, for
the non-rigid ICP of curves (ALGORITHMS §9.3, :mod:`hairgraph.hair.icp`) and the skinning
weights (§9.5, :mod:`hairgraph.hair.skinning`).

Both ask, for every query point, which segments of one polyline are nearest among those whose
arc-length interval lies within a window of the point's own arc-length position (so a match
cannot jump across the turns of a curl). The window start is a binary search on the sorted
joint arc lengths and the scan stops past the window's end, so a query costs its window's
segments only; a k-nearest selection with a window per query has no cheap numpy form (a dense
(points x segments x 3) table at 10,000 x 100 members x 99 bones is 1.2 GB). Both kernels sit
in this one module so that numba's on-disk cache of a kernel never outlives an edit of the
shared segment helper.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["closest_on_polylines", "nearest_segments"]


@njit(cache=True, nogil=True, inline="always")
def _to_segment(p0, p1, p2, pts, c, j):  # pragma: no cover
    """(u, d2): parameter in [0, 1] of the point of segment ``pts[c, j] -> pts[c, j + 1]``
    nearest to ``(p0, p1, p2)``, and the squared distance to it."""
    a0, a1, a2 = pts[c, j, 0], pts[c, j, 1], pts[c, j, 2]
    e0, e1, e2 = pts[c, j + 1, 0] - a0, pts[c, j + 1, 1] - a1, pts[c, j + 1, 2] - a2
    q0, q1, q2 = p0 - a0, p1 - a1, p2 - a2
    ee = e0 * e0 + e1 * e1 + e2 * e2
    u = 0.0
    if ee > 1e-18:
        u = min(max((q0 * e0 + q1 * e1 + q2 * e2) / ee, 0.0), 1.0)
    r0, r1, r2 = q0 - u * e0, q1 - u * e1, q2 - u * e2
    return u, r0 * r0 + r1 * r1 + r2 * r2


@njit(cache=True, nogil=True)
def _window_start(arc, c, lo):  # pragma: no cover
    """First segment of polyline ``c`` whose arc-length interval reaches ``lo``."""
    return max(np.searchsorted(arc[c], lo) - 1, 0)


@njit(cache=True, nogil=True)
def closest_on_polylines(y, ty, pts, arc, window, out, dist):  # pragma: no cover
    """Closest point of polyline ``c`` to each point ``y[c, i]``, among the segments whose
    normalised arc-length interval meets ``[ty[c, i] - window, ty[c, i] + window]``.

    Parameters
    ----------
    y : (C, n, 3) float64 query points.  ty : (C, n) float64 their normalised arc length.
    pts : (C, M, 3) float64 polylines, M >= 2.  arc : (C, M) float64 normalised arc length
        of their vertices, non-decreasing from 0 to 1.  window : float >= 0.
    out : (C, n, 3) float64, written: the closest points.  dist : (C, n) float64, written:
        the distances to them.

    A query with ty in [0, 1] always has a segment in its window; one outside with none in
    reach is matched against the whole polyline.
    """
    nseg = pts.shape[1] - 1
    for c in range(y.shape[0]):
        for i in range(y.shape[1]):
            p0, p1, p2 = y[c, i, 0], y[c, i, 1], y[c, i, 2]
            lo, hi = ty[c, i] - window, ty[c, i] + window
            j = _window_start(arc, c, lo)
            if j >= nseg or arc[c, j] > hi:
                j, hi = 0, np.inf
            best, bu, bj = np.inf, 0.0, 0
            while j < nseg and arc[c, j] <= hi:
                u, d2 = _to_segment(p0, p1, p2, pts, c, j)
                if d2 < best:
                    best, bu, bj = d2, u, j
                j += 1
            for k in range(3):
                out[c, i, k] = pts[c, bj, k] + bu * (pts[c, bj + 1, k] - pts[c, bj, k])
            dist[c, i] = np.sqrt(best)


@njit(cache=True, nogil=True, inline="always")
def _take_smallest(buf, n):  # pragma: no cover
    """(index, value) of the smallest of ``buf[:n]`` (the first on ties), which is then
    replaced by inf; (0, inf) when all are inf."""
    bj, bd = 0, np.inf
    for j in range(n):
        if buf[j] < bd:
            bj, bd = j, buf[j]
    buf[bj] = np.inf
    return bj, bd


@njit(cache=True, nogil=True)
def nearest_segments(x, tx, label, pts, arc, window, k, idx, dist):  # pragma: no cover
    """The ``k`` nearest segments (exact point-to-segment distance) of polyline
    ``label[s]`` to each sample ``x[s, i]``, among those whose normalised arc-length interval
    meets ``[tx[s, i] - window, tx[s, i] + window]``.

    The window's squared distances go to a buffer, from which the ``k`` smallest are taken
    by ``k`` passes (faster here than keeping a sorted k-best list while scanning: the scan
    runs toward the nearest segment, so nearly every segment would enter the list).

    Parameters
    ----------
    x : (N, m, 3) float samples.  tx : (N, m) float64 their normalised arc length (may
        exceed 1).  label : (N,) int64 polyline of each row, in [0, C).
    pts : (C, M, 3) float64 polylines.  arc : (C, M) float64 normalised joint arc lengths.
    window : float >= 0.  k : number of segments wanted, >= 1.
    idx : (N, m, k) int32, written: segment indices, nearest first (the lower index on
        ties).  dist : (N, m, k) float64, written: their distances; ``inf`` where the window
        held fewer than ``k`` segments (``idx`` then repeats the nearest). A sample with no
        segment in its window gets the last segment, at its true distance.
    """
    nseg = pts.shape[1] - 1
    buf = np.empty(nseg)
    for s in range(x.shape[0]):
        c = label[s]
        for i in range(x.shape[1]):
            p0, p1, p2 = x[s, i, 0], x[s, i, 1], x[s, i, 2]
            j_lo = _window_start(arc, c, tx[s, i] - window)
            j_hi = min(np.searchsorted(arc[c], tx[s, i] + window, side="right") - 1, nseg - 1)
            if j_lo > j_hi:  # nothing in reach: the last segment
                j_lo = j_hi = nseg - 1
            n = j_hi - j_lo + 1
            for j in range(n):
                buf[j] = _to_segment(p0, p1, p2, pts, c, j_lo + j)[1]
            first, d2 = _take_smallest(buf, n)
            idx[s, i, 0], dist[s, i, 0] = j_lo + first, np.sqrt(d2)
            for r in range(1, k):
                j, d2 = _take_smallest(buf, n)
                idx[s, i, r] = j_lo + (j if d2 < np.inf else first)
                dist[s, i, r] = np.sqrt(d2)
