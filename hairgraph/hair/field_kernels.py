"""Compiled loops of the database's field build (:mod:`hairgraph.hair.field`): the directed
splat of strand segments (ALGORITHMS §1.3) and Gauss–Seidel sweeps of the harmonic fill
(§1.4). Both visit millions of small items with data-dependent work (a segment's piece
count, a voxel's neighbours), which numpy can only do through large temporaries."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def splat_segments(a, b, origin, spacing, dims, piece, acc):  # pragma: no cover
    """Deposit every segment's pieces onto the 8 corners of their cells (``splat_strands``).

    a, b : (M, 3) float64 segment ends, mm.  origin (3,) float64 mm, spacing mm, dims (3,)
    int64 of the grid.  piece : the longest piece, mm.  acc : (Nx·Ny·Nz, 4) float32,
    accumulated in place: ``acc[q, :3] += w_q·ℓ/piece·t``, ``acc[q, 3] += w_q·ℓ/piece`` for a
    piece of length ℓ, unit tangent t, trilinear weight w_q at its midpoint (one 16-byte row
    per corner: a corner's four sums share a cache line). Segments that are not finite or
    shorter than 1e-9 mm, and pieces whose midpoint lies outside [0, N − 1] on an axis,
    deposit nothing.
    """
    nx, ny, nz = dims[0], dims[1], dims[2]
    sx, sy = ny * nz, nz
    ox = sx if nx > 1 else 0
    oy = sy if ny > 1 else 0
    oz = 1 if nz > 1 else 0
    for s in range(a.shape[0]):
        dx, dy, dz = b[s, 0] - a[s, 0], b[s, 1] - a[s, 1], b[s, 2] - a[s, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not (length > 1e-9) or not math.isfinite(length):
            continue
        k = max(int(math.ceil(length / piece)), 1)
        tx, ty, tz = dx / length, dy / length, dz / length
        amount = (length / k) / piece
        for j in range(k):
            t = (j + 0.5) / k
            u = (a[s, 0] + t * dx - origin[0]) / spacing
            v = (a[s, 1] + t * dy - origin[1]) / spacing
            w = (a[s, 2] + t * dz - origin[2]) / spacing
            if not (0.0 <= u <= nx - 1 and 0.0 <= v <= ny - 1 and 0.0 <= w <= nz - 1):
                continue
            iu = min(math.floor(u), max(nx - 2, 0))
            iv = min(math.floor(v), max(ny - 2, 0))
            iw = min(math.floor(w), max(nz - 2, 0))
            fu, fv, fw = u - iu, v - iv, w - iw
            base = (iu * ny + iv) * nz + iw
            for c in range(8):
                cu, cv, cw = (c >> 2) & 1, (c >> 1) & 1, c & 1
                q = base + cu * ox + cv * oy + cw * oz
                wq = ((fu if cu else 1.0 - fu) * (fv if cv else 1.0 - fv)
                      * (fw if cw else 1.0 - fw)) * amount
                acc[q, 0] += wq * tx
                acc[q, 1] += wq * ty
                acc[q, 2] += wq * tz
                acc[q, 3] += wq


@njit(cache=True, nogil=True)
def unit_vectors(v, eps, out):  # pragma: no cover
    """out (N, 3) ← v (N, 3) / ‖v‖ per row, 0 where ‖v‖ <= eps (``field.normalize``); out
    may be v."""
    for q in range(v.shape[0]):
        x, y, z = v[q, 0], v[q, 1], v[q, 2]
        n = math.sqrt(x * x + y * y + z * z)
        inv = 1.0 / n if n > eps else 0.0
        out[q, 0], out[q, 1], out[q, 2] = x * inv, y * inv, z * inv


@njit(cache=True, nogil=True)
def known_directions(acc, w_min, coherence_min, unit, coherence, known):  # pragma: no cover
    """From the splat sums (``splat_segments``) to §1.3's known set, per voxel in one pass.

    acc (N, 4) float32: the summed weighted tangents V and the summed weights W. Writes
    coherence (N,) float32 = clip(‖V‖ / W, 0, 1) (0 where W is 0), known (N,) bool = W >
    w_min and coherence > coherence_min, and unit (N, 3) float32 = V / ‖V‖ on known voxels,
    0 elsewhere.
    """
    for q in range(acc.shape[0]):
        x, y, z, w = acc[q, 0], acc[q, 1], acc[q, 2], acc[q, 3]
        norm = math.sqrt(x * x + y * y + z * z)
        c = min(max(norm / w, 0.0), 1.0) if w > 0 else 0.0
        coherence[q] = c
        ok = w > w_min and c > coherence_min and norm > 1e-8
        known[q] = ok
        inv = 1.0 / norm if ok else 0.0
        unit[q, 0], unit[q, 1], unit[q, 2] = x * inv, y * inv, z * inv


@njit(cache=True, nogil=True)
def block_sums(volume, blocks, factor):  # pragma: no cover
    """(M, 3) float32: the sum of ``volume (X, Y, Z, 3)`` over the ``factor**3`` voxels of each
    block (M, 3) int (block b covers voxels factor * b + (0..factor-1)^3, added in C order;
    voxels past the high end count as zero)."""
    nx, ny, nz = volume.shape[0], volume.shape[1], volume.shape[2]
    out = np.zeros((blocks.shape[0], 3), dtype=np.float32)
    for m in range(blocks.shape[0]):
        i0, j0, k0 = blocks[m, 0] * factor, blocks[m, 1] * factor, blocks[m, 2] * factor
        for i in range(i0, i0 + factor):
            for j in range(j0, j0 + factor):
                for k in range(k0, k0 + factor):
                    if i < nx and j < ny and k < nz:
                        for c in range(3):
                            out[m, c] += volume[i, j, k, c]
    return out


@njit(cache=True, nogil=True)
def block_mean_known(values, known, factor, out):  # pragma: no cover
    """out (cx, cy, cz, C) float64 ← the mean of ``values`` (Nx, Ny, Nz, C) over the known
    voxels of each ``factor**3`` block (0 where a block has none); returns the (cx, cy, cz)
    int64 count of known voxels per block."""
    nx, ny, nz = known.shape
    count = np.zeros(out.shape[:3], dtype=np.int64)
    out[...] = 0.0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if known[i, j, k]:
                    bi, bj, bk = i // factor, j // factor, k // factor
                    count[bi, bj, bk] += 1
                    for c in range(values.shape[3]):
                        out[bi, bj, bk, c] += values[i, j, k, c]
    _divide_counted(out, count)
    return count


@njit(cache=True, nogil=True)
def _divide_counted(out, count):  # pragma: no cover
    """out (cx, cy, cz, C) /= count (cx, cy, cz) where count > 0."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            for k in range(out.shape[2]):
                if count[i, j, k]:
                    out[i, j, k] /= count[i, j, k]


def coarse_cells(n_fine, factor, n_coarse):
    """Per fine index i of an axis: the coarse indices i0, i1 (int64) around its cell-centred
    coarse coordinate (i − (factor − 1)/2) / factor and the weight t (float32) of i1, clamped
    to the coarse voxels at the ends."""
    x = (np.arange(n_fine) - 0.5 * (factor - 1)) / factor
    i0 = np.clip(np.floor(x), 0, n_coarse - 1).astype(np.int64)
    return i0, np.minimum(i0 + 1, n_coarse - 1), np.clip(x - i0, 0.0, 1.0).astype(np.float32)


@njit(cache=True, nogil=True)
def prolong(coarse, cells, skip, out):  # pragma: no cover
    """out (Nx, Ny, Nz, C) float32 ← trilinear interpolation of coarse (cx, cy, cz, C) at the
    fine voxels, except where ``skip`` (Nx, Ny, Nz) bool, which keep their value. cells: per
    axis the (i0, i1, t) of :func:`coarse_cells`."""
    (ai0, ai1, at), (bi0, bi1, bt), (ci0, ci1, ct) = cells
    nx, ny, nz = skip.shape
    for i in range(nx):
        i0, i1, ti = ai0[i], ai1[i], at[i]
        for j in range(ny):
            j0, j1, tj = bi0[j], bi1[j], bt[j]
            for k in range(nz):
                if skip[i, j, k]:
                    continue
                k0, k1, tk = ci0[k], ci1[k], ct[k]
                for c in range(out.shape[3]):
                    a = coarse[i0, j0, k0, c] + tk * (coarse[i0, j0, k1, c] - coarse[i0, j0, k0, c])
                    b = coarse[i0, j1, k0, c] + tk * (coarse[i0, j1, k1, c] - coarse[i0, j1, k0, c])
                    d = coarse[i1, j0, k0, c] + tk * (coarse[i1, j0, k1, c] - coarse[i1, j0, k0, c])
                    e = coarse[i1, j1, k0, c] + tk * (coarse[i1, j1, k1, c] - coarse[i1, j1, k0, c])
                    lo = a + tj * (b - a)
                    out[i, j, k, c] = lo + ti * (d + tj * (e - d) - lo)


@njit(cache=True, nogil=True)
def band_system(state):  # pragma: no cover
    """The compact system of ``relax`` from a (Nx, Ny, Nz) uint8 ``state`` volume (0: takes
    no part, 1: known, fixed, 2: unknown).

    Returns taking_part (P,) int64 flat indices (C order) of the voxels with state > 0, rows
    (U,) int64 of the unknown ones among them that have a neighbour taking part, their
    neighbours (U, 6) int32 (P where there is none: outside the grid or state 0) and count
    (U,) float32 of neighbours taking part.
    """
    flat = state.ravel()
    row = np.full(flat.shape[0], -1, dtype=np.int32)
    p = 0
    u = 0
    for q in range(flat.shape[0]):
        if flat[q]:
            row[q] = p
            p += 1
            u += flat[q] == 2
    taking_part = np.empty(p, dtype=np.int64)
    rows = np.empty(u, dtype=np.int64)
    neighbours = np.empty((u, 6), dtype=np.int32)
    count = np.empty(u, dtype=np.float32)
    n = 0
    for q in range(flat.shape[0]):
        if flat[q]:
            taking_part[row[q]] = q
        if flat[q] == 2:
            found = _neighbour_rows(state.shape, row, q, p, neighbours[n])
            if found:
                rows[n], count[n] = row[q], found
                n += 1
    return taking_part, rows[:n], neighbours[:n], count[:n]


@njit(cache=True, nogil=True, inline="always")
def _neighbour_rows(shape, row, q, missing, out):  # pragma: no cover
    """out (6,) ← the rows of flat voxel q's neighbours (-x, +x, -y, +y, -z, +z), ``missing``
    where there is none (outside the grid or not taking part: row -1); returns how many."""
    ny, nz = shape[1], shape[2]
    pos = (q // (ny * nz), (q // nz) % ny, q % nz)
    strides = (ny * nz, nz, 1)
    found = 0
    for axis in range(3):
        for side in range(2):
            step = 1 if side else -1
            r = -1
            if 0 <= pos[axis] + step < shape[axis]:
                r = int(row[q + step * strides[axis]])
            out[2 * axis + side] = r if r >= 0 else missing
            found += r >= 0
    return found


@njit(cache=True, nogil=True)
def relax(values, rows, neighbours, count, sweeps, omega):  # pragma: no cover
    """``sweeps`` successive over-relaxation sweeps (factor ``omega``; 1 is Gauss–Seidel) of
    the discrete Laplace equation on some rows of a compact set of voxels.

    values : (P + 1, C) float32, the voxels that take part (known: fixed, and unknown), then
    one row of zeros; updated in place. rows : (U,) int64, the unknown voxels' rows, swept in
    this order. neighbours : (U, 6) int32 rows of their 6 neighbours, P for a neighbour that
    takes no part or lies outside the grid (adds nothing: zero flux, as in
    ``field.laplacian_system``). count : (U,) float32 > 0, the neighbours that take part.
    Each sweep moves every unknown voxel toward the mean m of its neighbours:
    x ← x + ω (m − x); sweeps alternate forward and backward through ``rows`` (symmetric
    SOR: a mirrored volume then relaxes almost exactly as the mirror of the original).
    """
    nch = values.shape[1]
    om = np.float32(omega)  # float32 arithmetic throughout: twice as fast as mixed
    n = rows.shape[0]
    for sweep in range(sweeps):
        for step in range(n):
            u = step if sweep % 2 == 0 else n - 1 - step  # forward, then backward (SSOR)
            q, w = rows[u], om / count[u]
            n0, n1, n2 = neighbours[u, 0], neighbours[u, 1], neighbours[u, 2]
            n3, n4, n5 = neighbours[u, 3], neighbours[u, 4], neighbours[u, 5]
            for c in range(nch):
                acc = (values[n0, c] + values[n1, c] + values[n2, c] + values[n3, c]
                       + values[n4, c] + values[n5, c])
                x = values[q, c]
                values[q, c] = x + (w * acc - om * x)
