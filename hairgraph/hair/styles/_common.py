"""Small vector helpers and step constants shared by the style modules."""

from __future__ import annotations

import numpy as np

STEP_MM = 1.0
MIN_STEPS = 12  # every strand takes at least this many steps (short hair gets finer steps)

def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    """0 at e0, 1 at e1 (either order), smooth in between; a step when e0 == e1."""
    x = np.asarray(x)
    if x.dtype != np.float32:
        x = x.astype(np.float64)
    if e0 == e1:
        return (x >= e1).astype(x.dtype)
    t = np.clip((x - e0) * (1.0 / (e1 - e0)), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def normalise(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = np.sqrt(dot(v, v))[..., None]
    out = v / np.maximum(n, 1e-12)
    if fallback is not None:
        bad = n[..., 0] < 1e-9
        out[bad] = np.broadcast_to(fallback, out.shape)[bad]
    return out


def tangent(v, n: np.ndarray) -> np.ndarray:
    """Component of ``v`` (3,) or (R, 3) tangent to unit normals ``n`` (R, 3), not normalised."""
    v = np.broadcast_to(np.asarray(v, dtype=np.float64), n.shape)
    return v - dot(v, n)[:, None] * n
