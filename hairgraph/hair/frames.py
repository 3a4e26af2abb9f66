"""Twist-free (parallel-transport, Bishop) frames along polylines, vectorised over strands.

A frame at a vertex is a pair of unit vectors ``(u, v)`` perpendicular to the tangent ``t``
with ``v = t x u``; along a polyline ``u`` turns only as much as the tangent does (no twist
about it), which makes it the frame to lay a curl, a card or a skin on.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "bishop_frames",
    "cross",
    "edge_tangents",
    "frames_along",
    "minimal_rotation",
    "perpendicular",
    "tangents",
    "transport",
    "transport_frames",
]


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


def perpendicular(t: np.ndarray, u0: np.ndarray | None) -> np.ndarray:
    """Unit vectors perpendicular to unit tangents ``t``, nearest to the references ``u0``.

    ``u0`` minus its component along ``t``, normalised; where ``u0`` is (nearly) parallel to
    ``t``, or None (then the reference is +x), ``t x z`` instead (and +y where ``t`` is ±z).

    Parameters
    ----------
    t : (S, 3) float unit tangents.  u0 : (S, 3) or (3,) float, or None.

    Returns
    -------
    (S, 3) unit vectors in the dtype of ``t``.
    """
    if u0 is None:
        u0 = np.array([1.0, 0.0, 0.0])
    u0 = np.broadcast_to(u0, t.shape)
    u = np.asarray(u0, dtype=t.dtype) - _dot(u0, t).astype(t.dtype)[:, None] * t
    alt = cross(t, np.array([0.0, 0.0, 1.0], dtype=t.dtype))
    u = np.where((_dot(u, u) < 1e-8)[:, None], alt, u)
    return _normalise(u, fallback=np.array([0.0, 1.0, 0.0]))


def transport(a: np.ndarray, b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Parallel transport of ``u`` from unit tangent ``a`` to unit tangent ``b`` (ALGORITHMS §9.4).

    Applies the minimal rotation taking ``a`` to ``b`` (about ``a x b``, by their angle:
    Rodrigues' formula in the closed form ``u - (a+b)·u/(1+a·b) (a+b) + 2 (a·u) b``), then
    removes any component along ``b`` and normalises. Where the tangents are (nearly)
    antiparallel (``1 + a·b <= 1e-6``) ``u`` is kept, which is the rotation by pi about ``u``
    when ``u`` is perpendicular to ``a``; ``a x b = 0`` with ``a = b`` keeps ``u`` too.

    Parameters
    ----------
    a, b : (S, 3) float unit tangents.  u : (S, 3) float unit vectors perpendicular to ``a``.

    Returns
    -------
    (S, 3) unit vectors perpendicular to ``b``, in the dtype of ``u`` (and a, b).
    """
    c = 1.0 + _dot(a, b)
    ok = c > 1e-6
    ab = a + b
    rot = u - (_dot(ab, u) / np.where(ok, c, 1.0))[:, None] * ab + 2.0 * _dot(a, u)[:, None] * b
    u = np.where(ok[:, None], rot, u)
    return _normalise(u - _dot(u, b)[:, None] * b, fallback=np.array([0.0, 1.0, 0.0]))


def minimal_rotation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation matrices taking unit vectors ``a`` to ``b`` about ``a x b``: the matrix form of
    :func:`transport`, ``I - (a+b)(a+b)ᵀ / (1 + a·b) + 2 b aᵀ``. Where the pair is (nearly)
    antiparallel, where any half turn about an axis perpendicular to ``a`` would do, it is the
    one about :func:`perpendicular` ``(a, None)`` (``transport`` turns about ``u`` instead).

    Parameters
    ----------
    a, b : (S, 3) float unit vectors.

    Returns
    -------
    (S, 3, 3) float64.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = 1.0 + _dot(a, b)
    ok = c > 1e-6
    ab = a + b
    rot = (np.eye(3) - ab[:, :, None] * ab[:, None, :] / np.where(ok, c, 1.0)[:, None, None]
           + 2.0 * b[:, :, None] * a[:, None, :])
    p = perpendicular(a, None)
    half = 2.0 * p[:, :, None] * p[:, None, :] - np.eye(3)
    return np.where(ok[:, None, None], rot, half)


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
    u = perpendicular(tc[:, 0], u0)
    uc = np.empty((s, sel.size, 3), dtype=np.float32)
    uc[:, 0] = u
    for j in range(1, sel.size):
        u = transport(tc[:, j - 1], tc[:, j], u)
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


def edge_tangents(x: np.ndarray) -> np.ndarray:
    """Unit edge tangents ``t_k = (x_{k+1} - x_k) / |.|`` of polylines (ALGORITHMS §9.4).

    A zero-length edge takes the tangent of the nearest earlier edge of non-zero length (of
    the first such edge if there is none before it); a polyline of zero length points down.

    Parameters
    ----------
    x : (S, M, 3) float, M >= 2.

    Returns
    -------
    (S, M - 1, 3) float64.
    """
    d = np.diff(np.asarray(x, dtype=np.float64), axis=1)
    n = np.sqrt(_dot(d, d))
    ok = n > 1e-9
    k = np.arange(d.shape[1])
    last = np.maximum.accumulate(np.where(ok, k, -1), axis=1)  # nearest earlier good edge
    first = np.argmax(ok, axis=1)[:, None]
    src = np.where(last < 0, first, last)
    t = d / np.maximum(n, 1e-12)[..., None]
    t = np.take_along_axis(t, src[..., None], axis=1)
    t[~ok.any(axis=1)] = (0.0, -1.0, 0.0)
    return t


def bishop_frames(x: np.ndarray, u0: np.ndarray | None = None) -> np.ndarray:
    """Twist-free (Bishop, space-parallel-transport) frames on the edges of polylines.

    ALGORITHMS §9.4 (Bergou et al. 2008 §4.2): the first frame's ``u`` is ``u0`` made
    perpendicular to the first edge (:func:`perpendicular`), and every next ``u`` is the
    previous one carried by the minimal rotation between consecutive edge tangents
    (:func:`transport`, re-orthonormalised at every edge); ``v = t x u``. Unlike
    :func:`transport_frames` (vertex frames on a coarse subset, for laying out curls), every
    edge is transported exactly: these are the skinning bones' material frames.

    Parameters
    ----------
    x : (S, M, 3) float, mm, M >= 2 vertices per polyline.
    u0 : (S, 3) or (3,) float reference for the first edge (e.g. the scalp normal at the
        root), or None (any perpendicular).

    Returns
    -------
    (S, M - 1, 3, 3) float64 rotation matrices with columns ``(t, u, v)`` per edge.
    """
    t = edge_tangents(x)
    s, b = t.shape[:2]
    out = np.empty((s, b, 3, 3))
    out[..., 0] = t
    u = perpendicular(t[:, 0], u0)
    out[:, 0, :, 1] = u
    for k in range(1, b):
        u = transport(t[:, k - 1], t[:, k], u)
        out[:, k, :, 1] = u
    out[..., 2] = cross(t, out[..., 1])
    return out



def frames_along(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parallel-transport frame ``(u, v)``, each (K, 3) float32, along one polyline ``c (K, 3)``."""
    u, v = transport_frames(c[None], None)
    return u[0], v[0]
