"""Twist-free (parallel-transport, Bishop) frames along polylines, vectorised over strands.

A frame at a vertex is a pair of unit vectors ``(u, v)`` perpendicular to the tangent ``t``
with ``v = t x u``; along a polyline ``u`` turns only as much as the tangent does (no twist
about it), which makes it the frame to lay a curl, a card or a skin on.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cross", "frames_along", "tangents", "transport_frames"]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _normalise(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = np.sqrt(_dot(v, v))[..., None]
    out = v / np.maximum(n, 1e-12)
    bad = n[..., 0] < 1e-9
    out[bad] = np.broadcast_to(fallback, out.shape)[bad]
    return out


def tangents(x: np.ndarray) -> np.ndarray:
    """Unit tangents (S, M, 3) of polylines x (S, M, 3) by central differences."""
    t = np.empty_like(x)
    t[:, 1:-1] = x[:, 2:] - x[:, :-2]
    t[:, 0] = x[:, 1] - x[:, 0]
    t[:, -1] = x[:, -1] - x[:, -2]
    return _normalise(t, fallback=np.array([0.0, -1.0, 0.0]))


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross for large stacks)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def transport_frames(x: np.ndarray, u0: np.ndarray | None, coarse: int = 40):
    """Parallel-transport (Bishop) frames along polylines.

    The transport runs on at most ``coarse`` vertices; the frame is interpolated in between
    and re-orthogonalised against the local tangent (the centrelines are smooth).

    Parameters
    ----------
    x : (S, M, 3) float, M >= 2.  u0 : (S, 3) initial reference, or None (any perpendicular).

    Returns
    -------
    u, v : (S, M, 3) float32 unit vectors perpendicular to the tangent at each vertex.
    """
    x = np.asarray(x, dtype=np.float32)
    s, m = x.shape[:2]
    t = tangents(x)
    sel = np.unique(np.round(np.linspace(0, m - 1, min(m, coarse))).astype(np.int64))
    tc = np.take(t, sel, axis=1)
    if u0 is None:
        u0 = np.broadcast_to(np.array([1.0, 0.0, 0.0]), (s, 3))
    u = np.asarray(u0, dtype=np.float32) - _dot(u0, tc[:, 0]).astype(np.float32)[:, None] * tc[:, 0]
    alt = cross(tc[:, 0], np.array([0.0, 0.0, 1.0], dtype=np.float32))
    u = np.where((_dot(u, u) < 1e-8)[:, None], alt, u)
    u = _normalise(u, fallback=np.array([0.0, 1.0, 0.0]))
    uc = np.empty((s, sel.size, 3), dtype=np.float32)
    uc[:, 0] = u
    for j in range(1, sel.size):
        a, b = tc[:, j - 1], tc[:, j]
        c = 1.0 + _dot(a, b)
        ok = c > 1e-6
        ab = a + b
        rot = u - (_dot(ab, u) / np.where(ok, c, 1.0))[:, None] * ab + 2.0 * _dot(a, u)[:, None] * b
        u = np.where(ok[:, None], rot, u)
        u = _normalise(u - _dot(u, b)[:, None] * b, fallback=np.array([0.0, 1.0, 0.0]))
        uc[:, j] = u
    if sel.size < m:
        pos = np.interp(np.arange(m), sel, np.arange(sel.size))
        j0 = np.minimum(pos.astype(np.int64), sel.size - 2)
        w = (pos - j0).astype(np.float32)[None, :, None]
        a = np.take(uc, j0, axis=1)
        us = a + w * (np.take(uc, j0 + 1, axis=1) - a)
    else:
        us = uc
    us -= _dot(us, t)[..., None] * t
    us = _normalise(us, fallback=np.array([0.0, 1.0, 0.0]))
    return us, cross(t, us)



def frames_along(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parallel-transport frame ``(u, v)``, each (K, 3) float32, along one polyline ``c (K, 3)``."""
    u, v = transport_frames(c[None], None)
    return u[0], v[0]
