"""Compiled inner loops of retrieval (ALGORITHMS §3.4): the exact Eq. 1 distances of a set of
strands, and the sample bound (see :func:`hairgraph.hair.retrieval._sample_bound` for what it
bounds and why it is exact).

Both are loops numpy can only run with large temporaries: the distances as (strands, samples)
tables per stroke point, the bound as a scatter-minimum (``np.minimum.at``) over a dense
(points x strands) table. Compiled, the distance loop stops a strand as soon as its partial
sum passes the threshold, and the bound keeps one float32 row per point, reset only where it
was written. Arithmetic matches the numpy formulation: float32 terms, float64 sums. The
faster variants (:func:`strand_distances_eq1`, :func:`sample_bound_group_sums`) give the same
values bit for bit as the plain ones (tests/test_retrieval.py checks it).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types

from hairgraph.hair.slp import slp_njit

__all__ = ["GROUP", "box_bound_sums", "bucket_samples", "disc_chords", "root_distances",
           "sample_bound_group_sums", "sample_bound_sums", "sample_bound_sums_into",
           "strand_boxes", "strand_distances", "strand_distances_eq1", "update_bests"]


@njit(cache=True, nogil=True)
def sample_bound_sums(gx, gy, gs, start, length, point, u, rad, alive):  # pragma: no cover
    """:func:`sample_bound_sums_into` into new arrays: (touched, lb) of ``len(alive)``
    strands."""
    count = len(alive)
    best = np.empty(count, dtype=np.float32)
    touched = np.empty(count, dtype=np.bool_)
    lb = np.empty(count)
    written = np.empty(count + 1, dtype=np.int32)
    return sample_bound_sums_into(gx, gy, gs, start, length, point, u, rad, alive, best,
                                  touched, lb, written)


@njit(cache=True, nogil=True)
def sample_bound_sums_into(gx, gy, gs, start, length, point, u, rad, alive, best, touched,
                           lb, written):  # pragma: no cover
    """Per strand, ``sum_i min(d_i, R)`` over the stroke points, where d_i is the distance
    from point i to the strand's nearest sample among the runs of point i.

    Parameters
    ----------
    gx, gy : (K,) float32 px, the sorted samples of the grid.  gs : (K,) int32 their strand.
    start, length : (J,) int64 runs of samples (grid indices), sorted by ``point``.
    point : (J,) int64, the stroke point of each run, in [0, P).
    u : (P, 2) float32 px, the stroke points.  rad : float32 R (px).
    alive : (count,) bool, the strands to bound; the samples of the others are skipped
        (they stay untouched: strands the caller knows cannot matter).
    best : (count,) float32, touched : (count,) bool, lb : (count,) float64 and written
        (count + 1,) int32: work and result arrays of the ``count`` strands, overwritten (the
        caller may keep them for the next call: memory the kernel had to take fresh each time
        costs more than the pass itself on the coarse copy's 410,000 strands).

    Returns
    -------
    touched : (count,) bool, strands with a sample in some run closer than R to its point
        (``d^2 < R^2`` in float32; a strand without one has every d_i >= R).
    lb : (count,) float64, the sum minus ``P R`` (0 where not touched): each point within R
        of the strand adds ``d_i - R`` (the others add min(d_i, R) - R = 0).

    One float32 per strand (its best d^2 for the current point, R^2 when it has none) is all
    the per-pair work reads and writes, without a branch (a pair farther than R leaves it as
    it was).
    """
    rad2 = rad * rad
    best[:] = rad2
    touched[:] = False
    lb[:] = 0.0
    j = 0
    while j < len(start):
        p = point[j]
        ux, uy = u[p, 0], u[p, 1]
        n_written = 0
        while j < len(start) and point[j] == p:
            for k in range(start[j], start[j] + length[j]):
                s = gs[k]
                if not alive[s]:  # a cell's samples run strand by strand: well predicted
                    continue
                dx = gx[k] - ux
                dy = gy[k] - uy
                d2 = dx * dx + dy * dy
                b = best[s]
                # Branch-free: the strand is listed (the slot kept) when this is its first
                # sample within R of the point (best is R^2 until then, and d2 < b <= R^2).
                written[n_written] = s
                n_written += (d2 < b) & (b == rad2)
                best[s] = min(b, d2)
            j += 1
        for w in range(n_written):
            s = written[w]
            lb[s] += np.sqrt(np.float64(best[s])) - rad
            touched[s] = True
            best[s] = rad2
    return touched, lb


#: Stroke points per group of :func:`sample_bound_group_sums` (one SIMD register of float32).
GROUP = 8


@njit(cache=True, nogil=True, inline="always")
def _dist2(x, y, ux, uy):  # pragma: no cover
    """Squared distance (float32 in, float32 out) of sample (x, y) to point (ux, uy)."""
    dx = x - ux
    dy = y - uy
    return dx * dx + dy * dy


@njit(cache=True, nogil=True, inline="always")
def _point_or_far(u, p, size, q):  # pragma: no cover
    """Point ``p + q`` of ``u`` (x, y), or a padding point far from every sample when the group
    has ``size`` <= q points (its d^2 ~ 1e36 > R^2: never within R)."""
    if q < size:
        return u[p + q, 0], u[p + q, 1]
    return np.float32(1e18), np.float32(1e18)


def _readonly(dtype, ndim: int, layout: str = "A"):
    """A numba array type that takes read-only (memory-mapped) and writable arrays alike."""
    return types.Array(dtype, ndim, layout, readonly=True)


_GROUP_SIGNATURE = types.Tuple((types.bool_[::1], types.float64[::1]))(
    _readonly(types.float32, 1), _readonly(types.float32, 1), _readonly(types.int32, 1),
    _readonly(types.int64, 1), _readonly(types.int64, 1), _readonly(types.int64, 1),
    _readonly(types.float32, 2), types.float32, _readonly(types.bool_, 1))


@slp_njit([_GROUP_SIGNATURE], cache=True, nogil=True)
def sample_bound_group_sums(gx, gy, gs, start, length, group, u, rad, alive):  # pragma: no cover
    """:func:`sample_bound_sums` (the same ``touched`` and ``lb``, bit for bit) with the
    stroke points taken GROUP = 8 at a time: the runs of a group cover the discs of its
    points (``group[j]`` = g for points ``GROUP g ..``), and each sample visited updates the
    eight points' bests of its strand, which sit side by side (32 bytes). Consecutive stroke
    points' discs overlap when R is larger than their spacing, so a group visits far fewer
    samples than its points one by one; the eight distances and minima, written as scalars,
    are one SIMD register each (compiled with SLP: :mod:`hairgraph.hair.slp`). Measured
    against 4 points a pass (medians of 10 rankings, two pairs of runs): long strokes whose
    sample bound reaches 20-50 px 0-12 % faster, the editor benchmark's 29 strokes the same.

    Parameters
    ----------
    start, length : (J,) int64 runs of samples, sorted by ``group``; each group's runs
        contain every sample within R of each of its points (more is harmless).
    group : (J,) int64, the point group of each run.
    Others as in :func:`sample_bound_sums`.
    """
    n_pts, count = u.shape[0], len(alive)
    rad2 = rad * rad
    best = np.full(count * GROUP, rad2, dtype=np.float32)
    touched = np.zeros(count, dtype=np.bool_)
    lb = np.zeros(count)
    written = np.empty(count + 1, dtype=np.int32)
    j = 0
    while j < len(start):
        g = group[j]
        p0 = g * GROUP
        size = min(GROUP, n_pts - p0)
        ux0, uy0 = _point_or_far(u, p0, size, 0)
        ux1, uy1 = _point_or_far(u, p0, size, 1)
        ux2, uy2 = _point_or_far(u, p0, size, 2)
        ux3, uy3 = _point_or_far(u, p0, size, 3)
        ux4, uy4 = _point_or_far(u, p0, size, 4)
        ux5, uy5 = _point_or_far(u, p0, size, 5)
        ux6, uy6 = _point_or_far(u, p0, size, 6)
        ux7, uy7 = _point_or_far(u, p0, size, 7)
        n_written = 0
        while j < len(start) and group[j] == g:
            for k in range(start[j], start[j] + length[j]):
                s = gs[k]
                if not alive[s]:
                    continue
                x = gx[k]
                y = gy[k]
                o = s * GROUP
                # eight scalars, not a loop: SLP packs them into one vector
                d0, d1 = _dist2(x, y, ux0, uy0), _dist2(x, y, ux1, uy1)
                d2, d3 = _dist2(x, y, ux2, uy2), _dist2(x, y, ux3, uy3)
                d4, d5 = _dist2(x, y, ux4, uy4), _dist2(x, y, ux5, uy5)
                d6, d7 = _dist2(x, y, ux6, uy6), _dist2(x, y, ux7, uy7)
                b0, b1, b2, b3 = best[o], best[o + 1], best[o + 2], best[o + 3]
                b4, b5, b6, b7 = best[o + 4], best[o + 5], best[o + 6], best[o + 7]
                # Listed once: the first sample within R of any of the points (all eight
                # bests are R^2 until then).
                written[n_written] = s
                fresh = (((b0 == rad2) & (b1 == rad2)) & ((b2 == rad2) & (b3 == rad2))) & (
                    ((b4 == rad2) & (b5 == rad2)) & ((b6 == rad2) & (b7 == rad2)))
                hit = (((d0 < b0) | (d1 < b1)) | ((d2 < b2) | (d3 < b3))) | (
                    ((d4 < b4) | (d5 < b5)) | ((d6 < b6) | (d7 < b7)))
                n_written += fresh & hit
                best[o], best[o + 1] = min(b0, d0), min(b1, d1)
                best[o + 2], best[o + 3] = min(b2, d2), min(b3, d3)
                best[o + 4], best[o + 5] = min(b4, d4), min(b5, d5)
                best[o + 6], best[o + 7] = min(b6, d6), min(b7, d7)
            j += 1
        for w in range(n_written):  # point by point, as sample_bound_sums adds them
            s = written[w]
            o = s * GROUP
            for q in range(GROUP):
                b = best[o + q]
                if b < rad2:
                    lb[s] += np.sqrt(np.float64(b)) - rad
                best[o + q] = rad2
            touched[s] = True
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


#: Stroke points per block of :func:`strand_distances_eq1` (one AVX register of float32).
_BLOCK = 8


@njit(nogil=True, inline="always")
def _min_d2(best, x, y, ux, uy):  # pragma: no cover
    """min(best, squared distance of sample (x, y) to point (ux, uy)), float32."""
    d2 = _dist2(x, y, ux, uy)
    return d2 if d2 < best else best


@njit(nogil=True, inline="always")
def _block_terms(uv, s, ux, uy, q0, terms):  # pragma: no cover
    """terms[q0 + b] = min_j ||(ux, uy)[q0 + b] - uv[s, j]|| (float32) for the 8 stroke
    points from q0 on, in one pass over the strand's samples.

    The 8 running minima are written out as scalars on purpose: the SLP vectoriser
    (:mod:`hairgraph.hair.slp`) keeps them in one SIMD register, where a loop over an array
    of 8 would be loads and stores."""
    p0, p1, p2, p3 = ux[q0], ux[q0 + 1], ux[q0 + 2], ux[q0 + 3]
    p4, p5, p6, p7 = ux[q0 + 4], ux[q0 + 5], ux[q0 + 6], ux[q0 + 7]
    r0, r1, r2, r3 = uy[q0], uy[q0 + 1], uy[q0 + 2], uy[q0 + 3]
    r4, r5, r6, r7 = uy[q0 + 4], uy[q0 + 5], uy[q0 + 6], uy[q0 + 7]
    a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = np.float32(np.inf)
    for j in range(uv.shape[1]):
        x = uv[s, j, 0]
        y = uv[s, j, 1]
        a0 = _min_d2(a0, x, y, p0, r0)
        a1 = _min_d2(a1, x, y, p1, r1)
        a2 = _min_d2(a2, x, y, p2, r2)
        a3 = _min_d2(a3, x, y, p3, r3)
        a4 = _min_d2(a4, x, y, p4, r4)
        a5 = _min_d2(a5, x, y, p5, r5)
        a6 = _min_d2(a6, x, y, p6, r6)
        a7 = _min_d2(a7, x, y, p7, r7)
    terms[q0], terms[q0 + 1] = np.sqrt(a0), np.sqrt(a1)
    terms[q0 + 2], terms[q0 + 3] = np.sqrt(a2), np.sqrt(a3)
    terms[q0 + 4], terms[q0 + 5] = np.sqrt(a4), np.sqrt(a5)
    terms[q0 + 6], terms[q0 + 7] = np.sqrt(a6), np.sqrt(a7)


_EQ1_SIGNATURE = types.float64[::1](
    _readonly(types.float32, 2), _readonly(types.float32, 3), _readonly(types.int64, 1),
    _readonly(types.int64, 1), types.int64, _readonly(types.float64, 1))


@slp_njit([_EQ1_SIGNATURE], cache=True, nogil=True)
def strand_distances_eq1(u, uv, sel, order, n_first, thr):  # pragma: no cover
    """Eq. 1 of one stroke against the strands ``uv[sel]``: :func:`strand_distances` without
    tangents or base, the same values bit for bit (the same float32 terms, summed in float64
    in the same order; a strand stops at the same stroke point), faster: each pass over a
    strand's samples serves a block of 8 stroke points (in ``order``), so a sample is read
    once per block and the 8 minima, independent, are computed side by side in one SIMD
    register (compiled with SLP, :mod:`hairgraph.hair.slp`). Parameters as in
    :func:`strand_distances`.

    Measured (20,000 random strands, a 138-point stroke, thresholds that stop 98 % of them,
    one core): 100 samples a strand 49 -> 9.3 ms, 26 samples 18 -> 5.2 ms, against the
    previous 4-point blocks compiled without SLP."""
    m = u.shape[0]
    blocks = (m + _BLOCK - 1) // _BLOCK
    ux = np.zeros(blocks * _BLOCK, dtype=np.float32)  # stroke points in evaluation order
    uy = np.zeros(blocks * _BLOCK, dtype=np.float32)
    pos = np.empty(m, dtype=np.int64)  # position of stroke point i in that order
    for q in range(m):
        ux[q] = u[order[q], 0]
        uy[q] = u[order[q], 1]
        pos[order[q]] = q
    out = np.empty(len(sel))
    terms = np.empty(blocks * _BLOCK, dtype=np.float32)
    for c in range(len(sel)):
        s = sel[c]
        partial = 0.0
        stopped = False
        for blk in range(blocks):
            q0 = blk * _BLOCK
            _block_terms(uv, s, ux, uy, q0, terms)
            for q in range(q0, min(q0 + _BLOCK, m)):
                if q >= n_first and partial * (1.0 - 1e-5) > thr[c]:
                    stopped = True
                    break
                partial += terms[q]
            if stopped:
                break
        if stopped:
            out[c] = np.inf
        else:
            total = 0.0
            for i in range(m):
                total += terms[pos[i]]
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


@njit(cache=True, nogil=True, inline="always")
def _clipped_index(v, origin, cell, count):  # pragma: no cover
    """``clip(floor((v - origin) / cell), 0, count - 1)`` as an int (float64 arithmetic): a
    grid coordinate, clipped (monotone, so samples outside the grid sit in its edge cells)."""
    return int(min(max(np.floor((np.float64(v) - origin) / cell), 0.0), count - 1.0))


@njit(cache=True, nogil=True)
def _cell_of(x, y, x0, y0, cell, cols, rows):  # pragma: no cover
    """Cell index ``row * cols + col`` of a point, coordinates clipped to the grid."""
    return _clipped_index(y, y0, cell, rows) * cols + _clipped_index(x, x0, cell, cols)


@njit(cache=True, nogil=True)
def disc_chords(u, r, x0, y0, cell, cols, rows):  # pragma: no cover
    """Per stroke point and grid row its disc spans, the cells under the disc's chord over
    the row's band (see :class:`hairgraph.hair.retrieval._Grid`; edge rows and columns reach
    to infinity, as the grid's clipped cell coordinates do).

    Parameters
    ----------
    u : (k, 2) float64 px, the points.  r : px, the discs' radius.
    x0, y0 : px, the grid's corner.  cell : px.  cols, rows : the grid's size in cells.

    Returns
    -------
    row, c0, c1, point : (J,) int64 each, by point then row: the row, its first and last
    column under the chord, and the point.
    """
    k = u.shape[0]
    r_lo = np.empty(k, dtype=np.int64)
    r_hi = np.empty(k, dtype=np.int64)
    total = 0
    for p in range(k):
        r_lo[p] = _clipped_index(u[p, 1] - r, y0, cell, rows)
        r_hi[p] = _clipped_index(u[p, 1] + r, y0, cell, rows)
        total += r_hi[p] - r_lo[p] + 1
    row = np.empty(total, dtype=np.int64)
    c0 = np.empty(total, dtype=np.int64)
    c1 = np.empty(total, dtype=np.int64)
    point = np.empty(total, dtype=np.int64)
    j = 0
    for p in range(k):
        ux, uy = u[p, 0], u[p, 1]
        for w in range(r_lo[p], r_hi[p] + 1):
            band_lo = y0 + w * cell if w > 0 else -np.inf
            band_hi = y0 + (w + 1) * cell if w < rows - 1 else np.inf
            gap = max(max(band_lo - uy, uy - band_hi), 0.0)
            half = np.sqrt(max(r * r - gap * gap, 0.0))
            row[j], point[j] = w, p
            c0[j] = _clipped_index(ux - half, x0, cell, cols)
            c1[j] = _clipped_index(ux + half, x0, cell, cols)
            j += 1
    return row, c0, c1, point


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


@njit(cache=True, nogil=True)
def root_distances(roots, valid, ux, uy, block):  # pragma: no cover
    """Squared distances of the roots to (ux, uy) and each group's nearest root, in one pass.

    Parameters
    ----------
    roots : (N, 2) float32 px, N = G block (group-major).  valid : (N,) bool.
    ux, uy : px, the stroke's first point.  block : strands per group.

    Returns
    -------
    d : (N,) float32 px^2, inf where not valid.  per_group : (G,) int64, the flat index of
        each group's nearest root (the first on ties; the group's first strand when none of
        its strands is valid).
    """
    n = roots.shape[0]
    d = np.empty(n, dtype=np.float32)
    per_group = np.empty(n // block, dtype=np.int64)
    ux32, uy32 = np.float32(ux), np.float32(uy)
    for g in range(n // block):
        best, arg = np.float32(np.inf), g * block
        for s in range(g * block, (g + 1) * block):
            dx = roots[s, 0] - ux32
            dy = roots[s, 1] - uy32
            v = dx * dx + dy * dy if valid[s] else np.float32(np.inf)
            d[s] = v
            if v < best:
                best, arg = v, s
        per_group[g] = arg
    return d, per_group


@njit(cache=True, nogil=True)
def update_bests(best, arg, idx, d, block):  # pragma: no cover
    """Each group's best (D, strand) with the evaluated strands' in place: the smallest D,
    the lowest flat index on ties (a lexicographic minimum: the order of ``idx`` does not
    matter).

    Parameters
    ----------
    best : (G,) float64 px and arg : (G,) int64, each group's best D and its flat strand
        index, updated in place.
    idx : (C,) int64 flat strand indices (group = index // block).  d : (C,) float64 px,
        their distances; those not finite (stopped strands) change nothing.
    """
    for c in range(len(idx)):
        v = d[c]
        if not np.isfinite(v):
            continue
        s = idx[c]
        g = s // block
        if v < best[g] or (v == best[g] and s < arg[g]):
            best[g], arg[g] = v, s


#: Strands per block of :func:`box_bound_sums` (eight float32 lanes of one SIMD register).
_LANES = 8


@njit(nogil=True, inline="always")
def _box_gap(lox, loy, hix, hiy, s, ux, uy):  # pragma: no cover
    """dist(u, box(s)) = ||max(lo - u, u - hi, 0)|| (float32 in, float64 out)."""
    gx = max(max(lox[s] - ux, ux - hix[s]), np.float32(0.0))
    gy = max(max(loy[s] - uy, uy - hiy[s]), np.float32(0.0))
    return np.float64(np.sqrt(gx * gx + gy * gy))


_BOX_SIGNATURE = types.float64[::1](
    _readonly(types.float32, 2), _readonly(types.int64, 1), _readonly(types.float32, 1, "C"),
    _readonly(types.float32, 1, "C"), _readonly(types.float32, 1, "C"),
    _readonly(types.float32, 1, "C"), _readonly(types.float64, 1))


@slp_njit([_BOX_SIGNATURE], cache=True, nogil=True)
def box_bound_sums(u, order, lox, loy, hix, hiy, thr):  # pragma: no cover
    """The box bound over every stroke point, ``LB(S) = sum_i dist(u_i, box(S)) <= D(U, S)``,
    of the strands whose threshold it does not pass.

    Each term is at most the strand's own Eq. 1 term (every sample lies in the box; float32
    rounding is monotone, so this holds term by term), and the sum is float64. Strands are
    taken eight at a time, consecutive (their box columns side by side: one SIMD register
    each), the stroke points in ``order``; a block stops once every strand in it has a partial
    sum above its threshold (the terms are >= 0, so the full sum would be too).

    Measured (10,000 random boxes, a 138-point stroke, every point summed, one core): 1.5 ms,
    where numpy's :func:`hairgraph.hair.retrieval._lb_sum` takes 12 ms.

    Parameters
    ----------
    u : (m, 2) float32 px.  order : (m,) int64, a permutation of the stroke points (spread
        points first stop far strands sooner).
    lox, loy, hix, hiy : (N,) float32 px, the strands' boxes.
    thr : (N,) float64 px, per strand; a negative value skips a strand.

    Returns
    -------
    (N,) float64 px: LB(S), or inf where LB(S) (1 - 1e-5) > thr.
    """
    count, m = len(thr), u.shape[0]
    out = np.empty(count)
    shrink = 1.0 - 1e-5
    full = count - count % _LANES
    for b in range(0, full, _LANES):
        t0, t1, t2, t3 = thr[b], thr[b + 1], thr[b + 2], thr[b + 3]
        t4, t5, t6, t7 = thr[b + 4], thr[b + 5], thr[b + 6], thr[b + 7]
        a0 = a1 = a2 = a3 = a4 = a5 = a6 = a7 = 0.0
        for q in range(m):
            p = order[q]
            ux, uy = u[p, 0], u[p, 1]
            # eight scalars, not a loop: SLP packs them into one vector
            a0 += _box_gap(lox, loy, hix, hiy, b, ux, uy)
            a1 += _box_gap(lox, loy, hix, hiy, b + 1, ux, uy)
            a2 += _box_gap(lox, loy, hix, hiy, b + 2, ux, uy)
            a3 += _box_gap(lox, loy, hix, hiy, b + 3, ux, uy)
            a4 += _box_gap(lox, loy, hix, hiy, b + 4, ux, uy)
            a5 += _box_gap(lox, loy, hix, hiy, b + 5, ux, uy)
            a6 += _box_gap(lox, loy, hix, hiy, b + 6, ux, uy)
            a7 += _box_gap(lox, loy, hix, hiy, b + 7, ux, uy)
            if q & 7 == 7 and ((a0 * shrink > t0) & (a1 * shrink > t1) & (a2 * shrink > t2)
                               & (a3 * shrink > t3) & (a4 * shrink > t4)
                               & (a5 * shrink > t5) & (a6 * shrink > t6)
                               & (a7 * shrink > t7)):
                break
        out[b], out[b + 1], out[b + 2], out[b + 3] = a0, a1, a2, a3
        out[b + 4], out[b + 5], out[b + 6], out[b + 7] = a4, a5, a6, a7
    for s in range(full, count):  # the last few, one by one
        a = 0.0
        for q in range(m):
            a += _box_gap(lox, loy, hix, hiy, s, u[order[q], 0], u[order[q], 1])
            if a * shrink > thr[s]:
                break
        out[s] = a
    for s in range(count):
        if out[s] * shrink > thr[s]:
            out[s] = np.inf
    return out
