"""Compiled helix-piece kernels for the piecewise-helix fit (ALGORITHMS §8.2, §8.4,
:mod:`hairgraph.hair.helix_fit`), and the closed form of a helix element they share with
:func:`hairgraph.hair.helix.helix_element`.

A piece is a helix element viewed orthographically (camera x, y; z is depth) with 9
parameters scaled by the piece's 2D length ``ell`` (mm) so that all are O(1):

* ``x[0:3]`` start point offset from the piece's origin, / ell;
* ``x[3:6]`` rotation vector: start frame ``F = Rot(x[3:6]) @ base`` (columns N, B, T);
* ``x[6]`` curvature * ell, ``x[7]`` torsion * ell, ``x[8]`` log(arc length / ell).

Its model points are sampled at ``dense`` points uniform in 3D arc length, then resampled at
given fractions of their 2D (x, y) length, which is how the fit compares a piece with its 2D
samples (uniform in 2D arc length). A piece's samples come as rows ``(x, y, zp, sx, sy)``:
the sample seen at the prior's depth ``zp`` and the slope ``(dx/dz, dy/dz)`` of its line of
sight, so that the residual is the distance from the model point to that line at the model's
depth -- exact for a pinhole as for parallel projection (slope 0).

Every fit needs this per piece with a Levenberg-Marquardt loop of forward differences;
compiled, one piece costs microseconds instead of the numpy call overhead per batch. All
kernels take a half-open range ``lo:hi`` of pieces so callers can split the work over
threads (they release the GIL). Every kernel sits in this one module so numba's on-disk
cache never outlives an edit of the shared helpers.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["element_into", "fit_pieces", "piece_points", "piece_terms"]

FD_STEP = 1e-6  # forward-difference step of the normalised parameters
GAIN_TOL = 1e-4  # a piece's fit stops when a step lowers its cost by less than this fraction
_SERIES = 0.05  # below this omega * s the element terms use their Taylor series


@njit(cache=True, nogil=True, inline="always")
def element_at(s, k, t):  # pragma: no cover
    """Point and unit tangent of a helix element (curvature k, torsion t, 1/mm) at arc
    length s in its start frame (N, B, T): ``(px, py, pz, tx, ty, tz)``.

    ``p = (k f2, k t f1, s - k^2 f1)``, ``T = (k f3, k t f2, 1 - k^2 f2)`` with
    ``f1 = (s - sin(ws)/w)/w^2``, ``f2 = (1 - cos ws)/w^2``, ``f3 = sin(ws)/w``.
    """
    w = np.sqrt(k * k + t * t)
    x = w * s
    if abs(x) < _SERIES:
        x2 = x * x
        f1 = s * s * s * (1.0 / 6.0 - x2 * (1.0 / 120.0 - x2 / 5040.0))
        f2 = s * s * (0.5 - x2 * (1.0 / 24.0 - x2 / 720.0))
        f3 = s * (1.0 - x2 * (1.0 / 6.0 - x2 / 120.0))
    else:
        sx = np.sin(x)
        f1 = (s - sx / w) / (w * w)
        f2 = (1.0 - np.cos(x)) / (w * w)
        f3 = sx / w
    return k * f2, k * t * f1, s - k * k * f1, k * f3, k * t * f2, 1.0 - k * k * f2


@njit(cache=True, nogil=True)
def element_into(s, k, t, pts, tan):  # pragma: no cover
    """:func:`element_at` over flat arrays ``s, k, t (n,)`` into ``pts, tan (n, 3)``."""
    for i in range(s.size):
        p0, p1, p2, t0, t1, t2 = element_at(s[i], k[i], t[i])
        pts[i, 0], pts[i, 1], pts[i, 2] = p0, p1, p2
        tan[i, 0], tan[i, 1], tan[i, 2] = t0, t1, t2


@njit(cache=True, nogil=True, inline="always")
def _frame(xb, base, f):  # pragma: no cover
    """Start frame ``f (3, 3) = Rot(xb[3:6]) @ base`` (Rodrigues, stable near 0)."""
    v0, v1, v2 = xb[3], xb[4], xb[5]
    th2 = v0 * v0 + v1 * v1 + v2 * v2
    if th2 < 1e-12:
        a, b = 1.0 - th2 / 6.0, 0.5 - th2 / 24.0
    else:
        th = np.sqrt(th2)
        a, b = np.sin(th) / th, (1.0 - np.cos(th)) / th2
    # R = I + a K + b K^2, K = [v]x, K^2 = v v^T - th2 I
    r = np.empty((3, 3))
    r[0, 0] = 1.0 + b * (v0 * v0 - th2)
    r[1, 1] = 1.0 + b * (v1 * v1 - th2)
    r[2, 2] = 1.0 + b * (v2 * v2 - th2)
    r[0, 1] = -a * v2 + b * v0 * v1
    r[1, 0] = a * v2 + b * v0 * v1
    r[0, 2] = a * v1 + b * v0 * v2
    r[2, 0] = -a * v1 + b * v0 * v2
    r[1, 2] = -a * v0 + b * v1 * v2
    r[2, 1] = a * v0 + b * v1 * v2
    for i in range(3):
        for j in range(3):
            f[i, j] = r[i, 0] * base[0, j] + r[i, 1] * base[1, j] + r[i, 2] * base[2, j]


@njit(cache=True, nogil=True)
def _dense_points(xb, base, ell, origin, dense, pts, f, ends):  # pragma: no cover
    """One piece's ``dense`` points (uniform in arc length) into ``pts``; ``ends (12,)`` =
    start point, end point, start tangent, end tangent.

    ``sin``/``cos`` of ``omega s`` advance by one rotation per sample; where ``omega s`` is
    small the Taylor series of :func:`element_at` is used instead.
    """
    _frame(xb, base, f)
    length = ell * np.exp(min(max(xb[8], -20.0), 20.0))
    k, t = xb[6] / ell, xb[7] / ell
    w = np.sqrt(k * k + t * t)
    h = length / (dense - 1)
    cd, sd = np.cos(w * h), np.sin(w * h)
    c, sn = 1.0, 0.0  # cos, sin of w s
    start = np.empty(3)
    for i in range(3):
        start[i] = origin[i] + ell * xb[i]
    for d in range(dense):
        s = h * d
        if w * s < _SERIES:
            p0, p1, p2, t0, t1, t2 = element_at(s, k, t)
        else:
            f1, f2 = (s - sn / w) / (w * w), (1.0 - c) / (w * w)
            p0, p1, p2 = k * f2, k * t * f1, s - k * k * f1
            t0, t1, t2 = k * sn / w, k * t * f2, 1.0 - k * k * f2
        c, sn = c * cd - sn * sd, sn * cd + c * sd
        for i in range(3):
            pts[d, i] = start[i] + f[i, 0] * p0 + f[i, 1] * p1 + f[i, 2] * p2
        if d == 0 or d == dense - 1:
            o = 6 if d == 0 else 9
            for i in range(3):
                ends[o + i] = f[i, 0] * t0 + f[i, 1] * t1 + f[i, 2] * t2
    for i in range(3):
        ends[i], ends[3 + i] = pts[0, i], pts[dense - 1, i]


@njit(cache=True, nogil=True)
def _resample_2d(pts, dense, fr, nfr, cum, out):  # pragma: no cover
    """``out[:nfr]``: the polyline ``pts[:dense]`` at fractions ``fr[:nfr]`` (sorted) of
    its 2D (x, y) length."""
    cum[0] = 0.0
    for d in range(1, dense):
        dx, dy = pts[d, 0] - pts[d - 1, 0], pts[d, 1] - pts[d - 1, 1]
        cum[d] = cum[d - 1] + np.sqrt(dx * dx + dy * dy)
    total = cum[dense - 1]
    j = 0
    for i in range(nfr):
        target = fr[i] * total
        while j < dense - 2 and cum[j + 1] <= target:
            j += 1
        span = cum[j + 1] - cum[j]
        u = 0.0 if span <= 0.0 else min(max((target - cum[j]) / span, 0.0), 1.0)
        for a in range(3):
            out[i, a] = pts[j, a] + u * (pts[j + 1, a] - pts[j, a])


@njit(cache=True, nogil=True)
def _piece_eval(
    xb, base, ell, origin, dense, fr, nfr, pts, cum, f, out, ends
):  # pragma: no cover
    """Evaluate one piece: ``out[:nfr]`` (3D) at the 2D-length fractions ``fr[:nfr]``
    (sorted) and ``ends`` (see :func:`_dense_points`)."""
    _dense_points(xb, base, ell, origin, dense, pts, f, ends)
    _resample_2d(pts, dense, fr, nfr, cum, out)


@njit(cache=True, nogil=True, inline="always")
def _ray_residual(model, q, i, spx):  # pragma: no cover
    """(rx, ry) px: model point i minus its sample's line of sight at the model's depth."""
    dz = model[i, 2] - q[i, 2]
    return ((model[i, 0] - q[i, 0] - dz * q[i, 3]) * spx,
            (model[i, 1] - q[i, 1] - dz * q[i, 4]) * spx)


@njit(cache=True, nogil=True)
def _residual(
    xb, base, ell, origin, dense, fr, q, spx, pts, cum, f, model, ends, r
):  # pragma: no cover
    """2D residual ``r (2M,)`` px of one piece against its samples ``q (M, 5)``; returns
    the sum of squares."""
    m = q.shape[0]
    _piece_eval(xb, base, ell, origin, dense, fr, m, pts, cum, f, model, ends)
    c = 0.0
    for i in range(m):
        r[2 * i], r[2 * i + 1] = _ray_residual(model, q, i, spx)
        c += r[2 * i] ** 2 + r[2 * i + 1] ** 2
    return c


@njit(cache=True, nogil=True)
def _normal(jac, r):  # pragma: no cover
    """``(J^T J, J^T r)`` of a small dense Jacobian ``(R, F)``."""
    nr, nf = jac.shape
    a, g = np.zeros((nf, nf)), np.zeros(nf)
    for i in range(nr):
        for j in range(nf):
            g[j] += jac[i, j] * r[i]
            for k in range(j, nf):
                a[j, k] += jac[i, j] * jac[i, k]
    for j in range(nf):
        for k in range(j):
            a[j, k] = a[k, j]
    return a, g


@njit(cache=True, nogil=True)
def _damped_solve(a, g, lam):  # pragma: no cover
    """``-(A + lam diag(A) + eps I)^-1 g`` for one small system."""
    n = a.shape[0]
    big = 0.0
    for i in range(n):
        big = max(big, a[i, i])
    m = a.copy()
    for i in range(n):
        m[i, i] += lam * a[i, i] + 1e-12 * max(big, 1e-300)
    return -np.linalg.solve(m, g)


@njit(cache=True, nogil=True)
def _fold(xb, bb, f):  # pragma: no cover
    """Fold the rotation ``xb[3:6]`` into the frame ``bb`` (``bb <- Rot(xb[3:6]) bb``) and
    zero it, so that derivatives by the rotation are taken at the identity."""
    _frame(xb, bb, f)
    bb[:, :] = f
    xb[3:6] = 0.0


@njit(cache=True, nogil=True)
def _analytic_column(col, ell, spx, q, model, ends, m, out):  # pragma: no cover
    """Exact derivative of a piece's terms row (the layout of :func:`piece_terms`) by a
    translation (``col`` 0-2) or the rotation about the view axis (``col`` 5, at the
    identity). Both move the whole piece rigidly in a way that keeps its 2D arc-length
    fractions, so the samples move with the points. Returns False for other columns."""
    if col <= 2:
        e = np.zeros(3)
        e[col] = ell
        for i in range(m):  # a depth change moves the point off its line of sight
            out[2 * i] = (e[0] - e[2] * q[i, 3]) * spx
            out[2 * i + 1] = (e[1] - e[2] * q[i, 4]) * spx
            out[2 * m + i] = e[2]
        for i in range(3):
            out[3 * m + i], out[3 * m + 3 + i] = e[i], e[i]
            out[3 * m + 6 + i], out[3 * m + 9 + i] = 0.0, 0.0
        return True
    if col != 5:
        return False
    s0, s1 = ends[0], ends[1]  # d/dv (v x (p - start)) with v along +z
    for i in range(m):
        out[2 * i] = -(model[i, 1] - s1) * spx
        out[2 * i + 1] = (model[i, 0] - s0) * spx
        out[2 * m + i] = 0.0
    o = 3 * m
    out[o], out[o + 1], out[o + 2] = 0.0, 0.0, 0.0
    out[o + 3], out[o + 4], out[o + 5] = -(ends[4] - s1), ends[3] - s0, 0.0
    out[o + 6], out[o + 7], out[o + 8] = -ends[7], ends[6], 0.0
    out[o + 9], out[o + 10], out[o + 11] = -ends[10], ends[9], 0.0
    return True


@njit(cache=True, nogil=True)
def fit_pieces(
    x, base, ell, origin, dense, q, spx, free, iterations, rms, lo, hi
):  # pragma: no cover
    """Levenberg-Marquardt fit of pieces ``lo:hi`` to their 2D samples, in place.

    Parameters
    ----------
    x : (B, 9) parameters, updated (the rotation ends up folded into ``base``: x[3:6] = 0).
    base : (B, 3, 3), updated.  ell : (B,) mm.  origin : (B, 3) mm.
    dense : (B,) int64 model samples.  q : (B, M, 5) samples ``(x, y, zp, sx, sy)``, mm,
        uniform in 2D length (see the module docstring).
    spx : (B,) px per mm.  free : (F,) int64 optimised parameter columns.
    iterations : Jacobians per piece, at most.  rms : (B,) written, the RMS 2D error, px.

    Translations and the in-plane rotation have exact derivative columns; the others are
    forward differences.
    """
    m = q.shape[1]
    nf = free.size
    fr = np.linspace(0.0, 1.0, m)
    dmax = max(dense.max(), 2)
    pts, cum, f = np.empty((dmax, 3)), np.empty(dmax), np.empty((3, 3))
    model, ends = np.empty((m, 3)), np.empty(12)
    r, rn = np.empty(2 * m), np.empty(2 * m)
    col_buf = np.empty(3 * m + 12)
    jac = np.empty((2 * m, nf))
    for b in range(lo, hi):
        xb, bb = x[b].copy(), base[b].copy()
        _fold(xb, bb, f)
        args = (bb, ell[b], origin[b], dense[b], fr, q[b], spx[b], pts, cum, f)
        cost = _residual(xb, *args, model, ends, r)
        model0, ends0 = model.copy(), ends.copy()
        lam = 1e-2
        for _ in range(iterations):
            for j in range(nf):
                if _analytic_column(free[j], ell[b], spx[b], q[b], model0, ends0, m, col_buf):
                    jac[:, j] = col_buf[: 2 * m]
                    continue
                xp = xb.copy()
                xp[free[j]] += FD_STEP
                _residual(xp, *args, model, ends, rn)
                for i in range(2 * m):
                    jac[i, j] = (rn[i] - r[i]) / FD_STEP
            step = _damped_solve(*_normal(jac, r), lam)
            xn = xb.copy()
            for j in range(nf):
                xn[free[j]] += step[j]
            cn = _residual(xn, *args, model, ends, rn)
            if cn < cost:
                gain = (cost - cn) / max(cost, 1e-300)
                xb, cost = xn, cn
                _fold(xb, bb, f)
                r[:], model0[:], ends0[:] = rn, model, ends
                lam = max(lam / 5.0, 1e-9)
                if gain < GAIN_TOL or cost < 1e-16:
                    break
            else:
                lam *= 5.0
                if lam > 1e6:
                    break
        x[b], base[b] = xb, bb
        rms[b] = np.sqrt(cost / m)


@njit(cache=True, nogil=True)
def piece_terms(
    x, base, ell, origin, dense, q, spx, with_jac, terms, jac, lo, hi
):  # pragma: no cover
    """Per-piece terms of the joint fit and (optionally) their derivatives.

    ``q (P, M, 5)`` as in :func:`fit_pieces`. ``terms (P, 3M + 12)``: 2D residuals (2M, px;
    to the samples' lines of sight), depths at the 2D fractions (M, mm),
    start point, end point, start tangent, end tangent (3 each). ``jac (P, 3M + 12, 9)``:
    derivatives by the piece's own 9 parameters (written if ``with_jac``; exact for the
    translations and the in-plane rotation, forward differences for the others). The
    rotation derivatives are taken at ``x[3:6]``, which must then be 0 (folded into base).
    """
    m = q.shape[1]
    fr = np.linspace(0.0, 1.0, m)
    dmax = max(dense.max(), 2)
    pts, cum, f = np.empty((dmax, 3)), np.empty(dmax), np.empty((3, 3))
    model, ends = np.empty((m, 3)), np.empty(12)
    model0, ends0 = np.empty((m, 3)), np.empty(12)
    row = np.empty(3 * m + 12)
    for b in range(lo, hi):
        args = (base[b], ell[b], origin[b], dense[b], fr, q[b], spx[b], pts, cum, f)
        _one_terms(x[b], *args, model0, ends0, terms[b])
        if not with_jac:
            continue
        for col in range(9):
            if _analytic_column(col, ell[b], spx[b], q[b], model0, ends0, m, row):
                jac[b, :, col] = row
                continue
            xp = x[b].copy()
            xp[col] += FD_STEP
            _one_terms(xp, *args, model, ends, row)
            for i in range(row.size):
                jac[b, i, col] = (row[i] - terms[b, i]) / FD_STEP


@njit(cache=True, nogil=True)
def _one_terms(
    xb, base, ell, origin, dense, fr, q, spx, pts, cum, f, model, ends, out
):  # pragma: no cover
    """One piece's row of :func:`piece_terms`."""
    m = q.shape[0]
    _piece_eval(xb, base, ell, origin, dense, fr, m, pts, cum, f, model, ends)
    for i in range(m):
        out[2 * i], out[2 * i + 1] = _ray_residual(model, q, i, spx)
        out[2 * m + i] = model[i, 2]
    for i in range(12):
        out[3 * m + i] = ends[i]


@njit(cache=True, nogil=True)
def piece_points(x, base, ell, origin, dense, fr, count, out, lo, hi):  # pragma: no cover
    """Points ``out (P, G, 3)`` of pieces at their 2D-length fractions ``fr (P, G)``
    (sorted; the first ``count[p]`` are used)."""
    dmax = max(dense.max(), 2)
    pts, cum, f, ends = np.empty((dmax, 3)), np.empty(dmax), np.empty((3, 3)), np.empty(12)
    for b in range(lo, hi):
        _piece_eval(x[b], base[b], ell[b], origin[b], dense[b], fr[b], count[b], pts, cum, f,
                    out[b], ends)
