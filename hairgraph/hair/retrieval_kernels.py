"""Compiled inner loops of retrieval (ALGORITHMS §3.4): the exact Eq. 1 distances of a set of
strands, and the sample bound (see :func:`hairgraph.hair.retrieval._sample_bound` for what it
bounds and why it is exact).

Both are loops numpy can only run with large temporaries: the distances as (strands, samples)
tables per stroke point, the bound as a scatter-minimum (``np.minimum.at``) over a dense
(points x strands) table. Compiled, the distance loop stops a strand as soon as its partial
sum passes the threshold, and the bound keeps one float32 row per point, reset only where it
was written. Arithmetic matches the numpy formulation: float32 terms, float64 sums.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["bucket_samples", "sample_bound_sums", "strand_boxes", "strand_distances"]


@njit(cache=True, nogil=True)
def sample_bound_sums(gx, gy, gs, start, length, point, u, rad, count):  # pragma: no cover
    """Per strand, ``sum_i min(d_i, R)`` over the stroke points, where d_i is the distance
    from point i to the strand's nearest sample among the runs of point i.

    Parameters
    ----------
    gx, gy : (K,) float32 px, the sorted samples of the grid.  gs : (K,) int32 their strand.
    start, length : (J,) int64 runs of samples (grid indices), sorted by ``point``.
    point : (J,) int64, the stroke point of each run, in [0, P).
    u : (P, 2) float32 px, the stroke points.  rad : float32 R (px).  count : strands.

    Returns
    -------
    touched : (count,) bool, strands with a sample in some run closer than R to its point
        (``d^2 < R^2`` in float32; a strand without one has every d_i >= R).
    lb : (count,) float64, the sum minus ``P R`` (0 where not touched): each point within R
        of the strand adds ``d_i - R`` (the others add min(d_i, R) - R = 0).

    One float32 per strand (its best d^2 for the current point, R^2 when it has none) is all
    the per-pair work reads: a pair farther than R touches no per-strand memory.
    """
    rad2 = rad * rad
    best = np.full(count, rad2, dtype=np.float32)
    touched = np.zeros(count, dtype=np.bool_)
    lb = np.zeros(count)
    written = np.empty(count, dtype=np.int32)
    j = 0
    while j < len(start):
        p = point[j]
        ux, uy = u[p, 0], u[p, 1]
        n_written = 0
        while j < len(start) and point[j] == p:
            for k in range(start[j], start[j] + length[j]):
                dx = gx[k] - ux
                dy = gy[k] - uy
                d2 = dx * dx + dy * dy
                if d2 < rad2:
                    s = gs[k]
                    b = best[s]
                    if d2 < b:
                        if b == rad2:  # first sample within R of this point
                            written[n_written] = s
                            n_written += 1
                        best[s] = d2
            j += 1
        for w in range(n_written):
            s = written[w]
            lb[s] += np.sqrt(np.float64(best[s])) - rad
            touched[s] = True
            best[s] = rad2
    return touched, lb


@njit(cache=True, nogil=True)
def _point_term(u, tu, i, uv, s, tg, c, w, direction):  # pragma: no cover
    """``min_j`` of the Eq. 1 (or §3.3) term of stroke point i against strand s (float32)."""
    ux, uy = u[i, 0], u[i, 1]
    best = np.float32(np.inf)
    for j in range(uv.shape[1]):
        dx = uv[s, j, 0] - ux
        dy = uv[s, j, 1] - uy
        t = dx * dx + dy * dy
        if direction:
            t = np.sqrt(t) + ((tg[c, j, 0] * (-w * tu[i, 0]) - (w * tu[i, 1]) * tg[c, j, 1]) + w)
        if t < best:
            best = t
    return best if direction else np.sqrt(best)


@njit(cache=True, nogil=True)
def strand_distances(u, uv, sel, order, n_first, base, thr, tu, tg, w):  # pragma: no cover
    """Eq. 1 (or the §3.3 variant) of one stroke against the strands ``uv[sel]``.

    Parameters
    ----------
    u : (m, 2) float32 px, the stroke.  uv : (N, n, 2) float32 px, projected strands.
    sel : (C,) int64 strands of ``uv`` to evaluate.
    order : (m,) int64, the stroke points in evaluation order; from the first ``n_first`` of
        them on, a strand whose ``base + partial sum`` (times 1 - 1e-5) exceeds ``thr`` stops
        (checked before each further point: its distance is > thr[c]).
    base : (C,) float64, added to each distance (the §3.3 root term, else 0).
    thr : (C,) float64, each strand's threshold (inf: the strand is finished).
    tu : (m, 2) float32 stroke tangents and tg : (C, n, 2) float32 strand tangents, for the
        §3.3 variant (both (0, 2) / (0, n, 2) for Eq. 1).  w : float32 the tangent weight.

    Returns
    -------
    (C,) float64 px: ``base + sum_i term_i`` summed in stroke-point order, inf where stopped.
    """
    m = u.shape[0]
    direction = tg.shape[0] > 0
    out = np.empty(len(sel))
    terms = np.empty(m, dtype=np.float32)
    for c in range(len(sel)):
        s = sel[c]
        partial = base[c]
        stopped = False
        for q in range(m):
            if q >= n_first and partial * (1.0 - 1e-5) > thr[c]:
                stopped = True
                break
            i = order[q]
            best = _point_term(u, tu, i, uv, s, tg, c, w, direction)
            terms[i] = best
            partial += best
        if stopped:
            out[c] = np.inf
        else:
            total = base[c]
            for i in range(m):
                total += terms[i]
            out[c] = total
    return out


@njit(cache=True, nogil=True)
def strand_boxes(uv, valid):  # pragma: no cover
    """Usable strands and their bounding boxes, in one pass over the samples.

    Parameters
    ----------
    uv : (N, n, 2) float32 px, projected strands; the samples of unusable strands are set to 0
        in place.  valid : (N,) bool.

    Returns
    -------
    ok : (N,) bool, valid with every sample finite.  lo, hi : (N, 2) float32 box corners
        (0 for unusable strands).
    """
    count, n = uv.shape[0], uv.shape[1]
    ok = np.zeros(count, dtype=np.bool_)
    lo = np.zeros((count, 2), dtype=np.float32)
    hi = np.zeros((count, 2), dtype=np.float32)
    for s in range(count):
        good = valid[s]
        x0, y0 = np.float32(np.inf), np.float32(np.inf)
        x1, y1 = np.float32(-np.inf), np.float32(-np.inf)
        for j in range(n):
            x, y = uv[s, j, 0], uv[s, j, 1]
            if not (np.isfinite(x) and np.isfinite(y)):
                good = False
                break
            x0, x1 = min(x0, x), max(x1, x)
            y0, y1 = min(y0, y), max(y1, y)
        if good:
            ok[s] = True
            lo[s, 0], lo[s, 1], hi[s, 0], hi[s, 1] = x0, y0, x1, y1
        else:
            uv[s] = 0.0
    return ok, lo, hi


@njit(cache=True, nogil=True)
def _cell_of(x, y, x0, y0, cell, cols, rows):  # pragma: no cover
    """Cell index ``row * cols + col`` of a point, coordinates clipped to the grid."""
    c = min(max(np.floor((np.float64(x) - x0) / cell), 0.0), cols - 1.0)
    r = min(max(np.floor((np.float64(y) - y0) / cell), 0.0), rows - 1.0)
    return int(r) * cols + int(c)


@njit(cache=True, nogil=True)
def bucket_samples(uv, strands, x0, y0, cell, cols, rows):  # pragma: no cover
    """The samples of ``uv[strands]`` sorted by grid cell (a stable counting sort).

    Parameters
    ----------
    uv : (N, n, 2) float32 px.  strands : (S,) int64, the strands to bucket.
    x0, y0 : px, the grid's corner.  cell : px.  cols, rows : the grid's size in cells.

    Returns
    -------
    start : (rows * cols + 1,) int64, each cell's first sample.  x, y : (S n,) float32 px.
    strand : (S n,) int32, each sample's strand.
    """
    n = uv.shape[1]
    start = np.zeros(rows * cols + 1, dtype=np.int64)
    for s in strands:
        for j in range(n):
            start[_cell_of(uv[s, j, 0], uv[s, j, 1], x0, y0, cell, cols, rows) + 1] += 1
    for c in range(rows * cols):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    total = len(strands) * n
    x = np.empty(total, dtype=np.float32)
    y = np.empty(total, dtype=np.float32)
    strand = np.empty(total, dtype=np.int32)
    for s in strands:
        for j in range(n):
            c = _cell_of(uv[s, j, 0], uv[s, j, 1], x0, y0, cell, cols, rows)
            k = fill[c]
            fill[c] += 1
            x[k], y[k], strand[k] = uv[s, j, 0], uv[s, j, 1], s
    return start, x, y, strand
