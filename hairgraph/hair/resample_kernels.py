"""Compiled arc-length resampling (:func:`hairgraph.hair.resample.resample_with_values`).

One pass per strand instead of a global search and five (S, samples, 3) temporaries; every
operation rounds as the vectorised numpy version did (float64 segment lengths summed in
``np.einsum``'s order, one running length over all strands, float32 interpolation), so the
results are bit for bit the same.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def running_length(pts, starts, counts):  # pragma: no cover
    """(P,) float64 running arc length over all strands of ``pts (P, 3)`` float64 (mm): the
    segment that would join two strands counts 0."""
    cum = np.empty(pts.shape[0])
    cum[0] = 0.0
    for s in range(counts.size):
        a = starts[s]
        if s > 0:
            cum[a] = cum[a - 1]
        for i in range(a + 1, a + counts[s]):
            d0 = pts[i, 0] - pts[i - 1, 0]
            d1 = pts[i, 1] - pts[i - 1, 1]
            d2 = pts[i, 2] - pts[i - 1, 2]
            cum[i] = cum[i - 1] + math.sqrt((d0 * d0 + d2 * d2) + d1 * d1)  # einsum's order
    return cum


@njit(cache=True, nogil=True, error_model="numpy")
def _segment(cum, lo, hi, target):  # pragma: no cover
    """Last index i in [lo, hi] with cum[i] <= target (lo if none), ``np.searchsorted``
    (side="right") - 1 clipped to the window."""
    a, b = lo, hi + 2  # search cum[lo:hi + 2], the strand's points
    while a < b:
        mid = (a + b) // 2
        if cum[mid] <= target:
            a = mid + 1
        else:
            b = mid
    return min(max(a - 1, lo), hi)


@njit(cache=True, nogil=True, error_model="numpy")
def sample_positions(cum, starts, counts, lin, idx, t):  # pragma: no cover
    """Fill ``idx (S, M)`` int64 (segment start) and ``t (S, M)`` float64 (fraction along
    it) of the ``M`` points at arc-length fractions ``lin (M,)`` of each strand; roots and
    tips exactly (t = 0 at the first segment, t = 1 at the last)."""
    m = lin.size
    for s in range(counts.size):
        lo, hi = starts[s], starts[s] + counts[s] - 2
        base = cum[lo]
        total = cum[hi + 1] - base
        for k in range(m):
            target = base + lin[k] * total
            i = _segment(cum, lo, hi, target)
            span = cum[i + 1] - cum[i]
            idx[s, k] = i
            t[s, k] = (target - cum[i]) / span if span > 0 else 0.0
        idx[s, 0], t[s, 0] = lo, 0.0
        idx[s, m - 1], t[s, m - 1] = hi, 1.0


@njit(cache=True, nogil=True, error_model="numpy")
def lerp_points(pts, idx, t, out):  # pragma: no cover
    """``out (S, M, 3) float32 = pts[idx] + float32(t) (pts[idx + 1] - pts[idx])`` for float32
    ``pts (P, 3)``."""
    for s in range(idx.shape[0]):
        for k in range(idx.shape[1]):
            i = idx[s, k]
            w = np.float32(t[s, k])
            for c in range(3):
                a = pts[i, c]
                out[s, k, c] = a + w * (pts[i + 1, c] - a)
