"""Compiled parts of the last collision pass (:func:`.collide.push_out`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def maybe_below(p, values, origin, upper, inv_h, strides, level):  # pragma: no cover
    """(N,) bool, conservative: False only where a grid's distance at ``p (N, 3)`` float64
    (mm) is surely >= ``level`` (:meth:`.collide.SdfSampler.maybe_below`: the nearest node's
    ``values`` (float32, flat) plus the distance to the grid box, within 0.9 spacing)."""
    out = np.empty(p.shape[0], dtype=np.bool_)
    for n in range(p.shape[0]):
        k, o0 = _node(p[n, 0], origin[0], upper[0], inv_h, strides[0])
        k1, o1 = _node(p[n, 1], origin[1], upper[1], inv_h, strides[1])
        k2, o2 = _node(p[n, 2], origin[2], upper[2], inv_h, strides[2])
        out[n] = values[k + k1 + k2] + math.sqrt((o0 * o0 + o2 * o2) + o1 * o1) < level
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _node(x, lo, hi, inv_h, stride):  # pragma: no cover
    """(flat offset of the nearest node along one axis, distance past the grid box)."""
    q = min(max(x, lo), hi)
    return np.int64(np.rint((q - lo) * inv_h)) * stride, x - q
