"""Collisions: the head SDF and body samplers, pushing points out, the face keep-out zone."""

from __future__ import annotations

import functools

import numpy as np

from hairgraph.hair.grid import trilinear_index
from hairgraph.hair.head import SDFGrid, body_sdf

from ._common import dot, normalise

# Keep-out zone in front of the face (front view superellipse, active for z > FACE_Z0):
# hair slides around the eyes, nose and mouth instead of hanging over them.
FACE_C = (0.0, -32.0)  # x, y centre, mm
FACE_AXES = (50.0, 76.0)  # semi-axes, mm; top edge y = 44 (brows at ~37)
FACE_Z0 = 30.0
MIN_CLEARANCE = 0.5  # mm, every point but the root ends at least this far out of the head

class SdfSampler:
    """Fast trilinear head SDF + gradient (one gather of a 4-channel grid per query).

    Distances equal ``SDFGrid.sample`` inside the grid box; outside the box the distance is a
    lower bound (distance to the box plus the clamped box value), enough for collisions.
    """

    def __init__(self, sdf) -> None:
        self.sdf = sdf
        self.grid = all(hasattr(sdf, a) for a in ("values", "origin", "spacing"))
        if not self.grid:
            return
        if not isinstance(sdf, SDFGrid):
            sdf = SDFGrid(origin=np.asarray(sdf.origin, dtype=np.float64),
                          spacing=float(sdf.spacing), values=np.asarray(sdf.values))
        self.flat = sdf.table  # (value, gradient) per node, cached on the SDFGrid
        self.shape = sdf.grid.dims
        self.origin = sdf.grid.origin
        self.h = sdf.grid.spacing
        self.upper = sdf.grid.upper
        self.origin32 = self.origin.astype(np.float32)
        self.upper32 = self.upper.astype(np.float32)
        self.strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1], dtype=np.int64)

    def maybe_below(self, p: np.ndarray, level: float) -> np.ndarray:
        """(N,) bool, conservative: False only where the distance is surely >= ``level``.

        Uses the nearest node; a distance field changes by at most the node spacing times
        sqrt(3) / 2 between a point and its nearest node.
        """
        if not self.grid:
            return np.ones(len(p), dtype=bool)
        from .collide_kernels import maybe_below

        return maybe_below(np.ascontiguousarray(p, dtype=np.float64), self.flat[:, 0], self.origin,
                           self.upper, 1.0 / self.h, self.strides, level + 0.9 * self.h)

    def __call__(self, p: np.ndarray, raw: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(d (N,) mm, grad (N, 3)) at points p (N, 3) mm, in p's float precision.

        The gradient is a unit vector, or the interpolated gradient itself when ``raw``.
        """
        if not self.grid:
            d, g = self.sdf.sample(p)
            return np.asarray(d, dtype=np.float64), np.asarray(g, dtype=np.float64)
        single = p.dtype == np.float32
        lo, hi = (self.origin32, self.upper32) if single else (self.origin, self.upper)
        q = np.clip(p, lo, hi)
        f = (q - lo) * (1.0 / self.h)
        c = trilinear_index(self.flat, self.shape, f)
        ft = np.float32 if single else np.float64
        d = c[:, 0].astype(ft)
        if raw:
            return d, c[:, 1:].astype(ft)
        g = normalise(c[:, 1:].astype(ft), fallback=np.array([0.0, 1.0, 0.0], dtype=ft))
        out = p - q
        dist = np.sqrt(dot(out, out))
        far = np.flatnonzero(dist > 0)
        if far.size:
            d[far] = np.maximum(d[far], 0.0) + dist[far]
            g[far] = normalise(out[far] + np.maximum(d[far] - dist[far], 0.0)[:, None] * g[far])
        return d, g


BODY_TOP_Y = -80.0  # body_sdf cannot be < 12 mm above this height
_BODY_BOX = ((-240.0, -720.0, -210.0), (240.0, -60.0, 170.0))
_BODY_GRID_MM = 4.0
# Extra clearance from the body while growing: the grid's error (< ~1 mm) then never lets a
# strand touch the analytic body, so the last collision pass rarely needs it.
BODY_MARGIN = 1.5


@functools.lru_cache(maxsize=1)
def body_sampler() -> SdfSampler:
    """Trilinear sampler of :func:`body_sdf` on a 4 mm grid, built once per process (~0.5 s).

    The analytic body is smooth (radii >= 46 mm), so trilinear interpolation of it is within
    ~0.05 mm; the final collision pass uses the analytic :func:`body_sdf` anyway.
    """
    lo, hi = np.array(_BODY_BOX[0]), np.array(_BODY_BOX[1])
    n = np.ceil((hi - lo) / _BODY_GRID_MM).astype(int) + 1
    axes = [lo[i] + _BODY_GRID_MM * np.arange(n[i]) for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    vals = body_sdf(pts).reshape(tuple(n)).astype(np.float32)
    return SdfSampler(SDFGrid(origin=lo, spacing=_BODY_GRID_MM, values=vals))


def push_out(p: np.ndarray, sampler: SdfSampler, clear: float, rounds: int = 2) -> np.ndarray:
    """Project points (N, 3) out of the head (grid) and the analytic body to ``clear`` mm.

    In place. Rounds alternate the two fields (they meet at the neck); after the first, only
    the points moved by the previous round are checked again.
    """
    body = body_sampler()
    check = np.arange(len(p))
    for _ in range(rounds):
        moved = np.zeros(len(p), dtype=bool)
        todo = check[sampler.maybe_below(p[check], clear)]
        for _ in range(3):
            if todo.size == 0:
                break
            q = p[todo]
            d, g = sampler(q)
            bad = d < clear
            q[bad] += (clear - d[bad] + 0.05)[:, None] * g[bad]
            p[todo] = q
            moved[todo[bad]] = True
            todo = todo[bad]
        low = check[p[check, 1] < BODY_TOP_Y]
        low = low[body.maybe_below(p[low], clear + 1.5)]
        todo = low[body(p[low])[0] < clear + 1.5]  # the body grid is within ~1 mm of body_sdf
        for _ in range(5):
            if todo.size == 0:
                break
            q = p[todo]
            d = body_sdf(q)
            bad = d < clear
            if bad.any():
                # body_sdf is not a true distance (its gradient can be ~0.5): Newton steps.
                _, g = body(q[bad], raw=True)
                g2 = np.maximum(dot(g, g), 0.2)
                q[bad] += ((clear - d[bad] + 0.05) / g2)[:, None] * g
            p[todo] = q
            moved[todo[bad]] = True
            todo = todo[bad]
        check = np.flatnonzero(moved)
        if check.size == 0:
            break
    return p


def face_push(p: np.ndarray, margin: float = 2.0) -> None:
    """Move points inside the face keep-out zone to its edge (x-y plane), in place."""
    sel = np.flatnonzero(
        (p[:, 2] > FACE_Z0) & (np.abs(p[:, 0]) < FACE_AXES[0] + margin) & (p[:, 1] < 50.0)
    )
    if sel.size == 0:
        return
    a, b = FACE_AXES[0] + margin, FACE_AXES[1] + margin
    x = p[sel, 0] / a
    y = (p[sel, 1] - FACE_C[1]) / b
    s = (x**4 + y**4) ** 0.25
    inside = s < 1.0
    if not inside.any():
        return
    idx = sel[inside]
    x, y, s = x[inside], y[inside], s[inside]
    # Radial projection of the superellipse; a point on the centre line goes sideways.
    x = np.where(np.abs(x) < 1e-6, np.where(p[idx, 0] >= 0, 1e-3, -1e-3), x)
    scale = 1.0 / np.maximum(s, 1e-6)
    p[idx, 0] = x * scale * a
    p[idx, 1] = FACE_C[1] + y * scale * b


# ---------------------------------------------------------------------------------------------
# Roots and scalp regions.
# ---------------------------------------------------------------------------------------------
