"""Non-rigid ICP of curves (ALGORITHMS §9.3; paper §5.3, after Li et al. 2009).

The helix-fitted centre strand S_f (which carries the curls recovered from the photo) is
aligned to its cluster's centre strand S_c (which carries the hairstyle's large-scale course)
by a displacement field ``d`` on S_f's samples; the result S_d = S_f + d keeps S_f's curls
and follows S_c. Every iteration k = 1..K (K = 40 [paper]):

1. correspondences: each sample ``y_i = S_f,i + d_i`` is matched with its closest point
   ``c_i`` on the polyline S_c, among the segments within ±``window`` (0.15) of its own
   normalised arc length (a match cannot jump across the turns of a curl);
2. the linear solve ``(W + λ_k LᵀL) d = W (c - S_f)`` with ``L`` the second difference along
   the strand (bending), ``W = diag(w_i)`` (1, or Huber down-weighting) and the root row
   removed;
3. λ_k decreases geometrically from λ_0 = 10³ to λ_end over the iterations.

``LᵀL`` acts as a low-pass filter on ``d`` with gain ``1 / (1 + λ (2 sin(ω h / 2))⁴)`` at
spatial frequency ω (h the sample spacing): :func:`curl_stiffness` picks λ_end so that the
curl frequency passes with gain ≤ 0.1 (the displacement does not undo S_f's curls) while
the large-scale course still follows S_c.

Root constraint. S_f's root is moved onto S_c's (``d_0 = S_c,0 - S_f,0``, which is 0 when
§9.2 has already translated S_f there) and stays there: a constant displacement is in
``L``'s null space, so the other samples are solved for ``d_i - d_0`` with the root row
removed, exactly the ``d_0 = 0`` system of §9.3 on the translated S_f.

All curves are solved at once: the correspondences by one compiled windowed closest-segment
search over every (curve, sample) (:mod:`hairgraph.hair.curve_kernels`), the systems by one
batched pentadiagonal LDLᵀ solve (each curve has its own λ_k and weights; the band is 5
wide, so a solve is O(n)). 300 curves x 100 samples x 40 iterations take about 0.5 s of
CPU on one core, 85 % of it in the correspondences (benchmarks/skinning.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from hairgraph.hair.curve_kernels import closest_on_polylines
from hairgraph.hair.resample import arc_lengths, resample_fixed

__all__ = [
    "CurveICP",
    "curl_stiffness",
    "nonrigid_icp",
    "normalised_arc",
    "stiffness_schedule",
]

LAMBDA_START = 1e3  # λ_0 [default, ALGORITHMS §9.3]
LAMBDA_STRAIGHT = 1.0  # λ_end for strands without curls [default]


@dataclass(frozen=True)
class CurveICP:
    """Result of :func:`nonrigid_icp`.

    Attributes
    ----------
    points : (C, n, 3) float32, mm: the deformed curves S_d, root first.
    mean_distance : (C, K + 1) float64, mm: per curve, the mean distance of its samples to
        their correspondences on the target before each of the K iterations, and after the
        last (column K).
    """

    points: np.ndarray
    mean_distance: np.ndarray


def normalised_arc(points: np.ndarray) -> np.ndarray:
    """(C, n) float64 arc length along each curve divided by its length, 0 at the root and 1
    at the tip; a curve of zero length gets uniform parameters. ``points`` (C, n, 3) mm."""
    arc = arc_lengths(points)
    total = arc[:, -1:]
    uniform = np.broadcast_to(np.linspace(0.0, 1.0, arc.shape[1]), arc.shape)
    return np.where(total > 1e-9, arc / np.maximum(total, 1e-12), uniform)


def curl_stiffness(period_mm, spacing_mm, gain: float = 0.1,
                   largest: float = LAMBDA_START) -> np.ndarray:
    """λ_end at which the bending filter passes a curl of arc-length period ``period_mm``
    with ``gain`` (ALGORITHMS §9.3): ``(1/gain - 1) / (2 sin(π h / P))⁴``.

    Parameters
    ----------
    period_mm : (C,) or scalar float, mm of arc per turn of the curl (``2π/ω`` of the fitted
        helix); inf, NaN or non-positive means no curl (λ_end = 1).
    spacing_mm : (C,) or scalar float, the sample spacing h, mm.
    gain : the largest gain allowed at the curl frequency, in (0, 1).
    largest : the cap (λ_0): a "curl" of a period comparable to the strand is its course,
        which the displacement must still be free to follow.

    Returns
    -------
    (C,) or scalar float64 in [1, largest]. Example: h = 2.5 mm, P = 20 mm gives about 26.
    """
    p = np.asarray(period_mm, dtype=np.float64)
    h = np.asarray(spacing_mm, dtype=np.float64)
    curly = np.isfinite(p) & (p > 0)
    s = np.sin(np.pi * h / np.where(curly, p, 1.0))
    # Periods under two samples alias: the filter's strongest gain (at the Nyquist rate).
    s = np.where(p > 2 * h, s, 1.0)
    lam = (1.0 / gain - 1.0) / np.maximum((2.0 * s) ** 4, 1e-300)
    return np.where(curly, np.clip(lam, LAMBDA_STRAIGHT, largest), LAMBDA_STRAIGHT)


def stiffness_schedule(iterations: int, lambda_end, lambda_start: float = LAMBDA_START):
    """(K, C) float64 λ_k, geometric from ``lambda_start`` (k = 0) to ``lambda_end`` (the
    last iteration), for ``lambda_end`` (C,) or a scalar (then C = 1)."""
    end = np.atleast_1d(np.asarray(lambda_end, dtype=np.float64))
    if iterations == 1:
        return end[None, :].copy()
    f = np.linspace(0.0, 1.0, iterations)[:, None]
    return lambda_start * (end[None, :] / lambda_start) ** f


def _bending_bands(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Diagonals (n-1,), (n-2,), (n-3,) of ``LᵀL`` (L the (n-2, n) second difference) with
    the root row and column removed."""
    diag = np.zeros(n)
    off1 = np.zeros(max(n - 1, 0))
    if n >= 3:
        diag[:-2] += 1.0
        diag[1:-1] += 4.0
        diag[2:] += 1.0
        off1[:-1] -= 2.0
        off1[1:] -= 2.0
    off2 = np.ones(max(n - 2, 0)) if n >= 3 else np.zeros(max(n - 2, 0))
    return diag[1:], off1[1:], off2[1:]


@njit(cache=True, nogil=True)
def _ldl_factor(a0, a1, a2, dd, l1, l2):  # pragma: no cover
    """LDLᵀ of one symmetric pentadiagonal matrix. a0, a1, a2 : (m,) its diagonal and its
    sub-diagonals padded in front (``a1[i] = A[i, i-1]``, ``a2[i] = A[i, i-2]``, 0 where
    that is outside). dd, l1, l2 : (m + 4,), written from index 2 on; entries 0, 1 (and
    m + 2, m + 3 of l1, l2) are pads: dd = 1, l = 0."""
    for i in range(a0.size):
        j = i + 2
        l2[j] = a2[i] / dd[j - 2]
        l1[j] = (a1[i] - l2[j] * dd[j - 2] * l1[j - 1]) / dd[j - 1]
        dd[j] = a0[i] - l1[j] * l1[j] * dd[j - 1] - l2[j] * l2[j] * dd[j - 2]


@njit(cache=True, nogil=True)
def _ldl_substitute(dd, l1, l2, b, z):  # pragma: no cover
    """Solve ``L D Lᵀ x = b`` for one column ``b (m,)`` in place, from :func:`_ldl_factor`'s
    padded factors; z : (m + 4,) work buffer."""
    m = b.size
    z[:] = 0.0
    for i in range(m):  # L z = b, z stored from index 2
        j = i + 2
        z[j] = b[i] - l1[j] * z[j - 1] - l2[j] * z[j - 2]
    for i in range(m - 1, -1, -1):  # D Lᵀ x = z, x stored in z[2:], z[m+2:] = 0
        j = i + 2
        z[j] = z[j] / dd[j] - l1[j + 1] * z[j + 1] - l2[j + 2] * z[j + 2]
        b[i] = z[j]


@njit(cache=True, nogil=True)
def _solve_pentadiagonal(a0, a1, a2, rhs):  # pragma: no cover
    """Solve symmetric positive-definite pentadiagonal systems in place.

    a0, a1, a2 : (C, m) diagonal and padded sub-diagonals (see :func:`_ldl_factor`).
    rhs : (C, m, 3), overwritten with the solutions.
    """
    m = a0.shape[1]
    dd = np.ones(m + 4)
    l1 = np.zeros(m + 4)
    l2 = np.zeros(m + 4)
    z = np.zeros(m + 4)
    col = np.empty(m)
    for c in range(a0.shape[0]):
        _ldl_factor(a0[c], a1[c], a2[c], dd, l1, l2)
        for k in range(3):
            col[:] = rhs[c, :, k]
            _ldl_substitute(dd, l1, l2, col, z)
            rhs[c, :, k] = col


def _fit_step(src, corr, dist, lam, bands, huber_mm):
    """Displacements (C, n, 3) minimising ``Σ w |src + d - corr|² + λ |L d|²`` with
    ``d_0 = 0``, for per-curve ``lam`` (C,)."""
    w = np.ones_like(dist) if huber_mm is None else huber_mm / np.maximum(dist, huber_mm)
    b0, b1, b2 = bands
    a0 = w[:, 1:] + lam[:, None] * b0
    a1 = np.zeros_like(a0)
    a1[:, 1:] = lam[:, None] * b1
    a2 = np.zeros_like(a0)
    a2[:, 2:] = lam[:, None] * b2
    rhs = w[:, 1:, None] * (corr[:, 1:] - src[:, 1:])
    _solve_pentadiagonal(a0, a1, a2, rhs)
    d = np.zeros_like(src)
    d[:, 1:] = rhs
    return d


def nonrigid_icp(source: np.ndarray, target: np.ndarray, iterations: int = 40,
                 lambda_end=LAMBDA_STRAIGHT, lambda_start: float = LAMBDA_START,
                 window: float = 0.15, huber_mm: float | None = None,
                 resample: bool = True) -> CurveICP:
    """Align curves ``source`` (S_f) to curves ``target`` (S_c) by non-rigid ICP (§9.3).

    Parameters
    ----------
    source : (C, n, 3) float, mm, root first, n >= 2: the curves to deform (S_f).
    target : (C, M, 3) float, mm, root first, M >= 2: what to align them to (S_c).
    iterations : K, 40 [paper].
    lambda_end : (C,) or scalar, the last iteration's bending weight (see
        :func:`curl_stiffness`; 1 for strands without curls).
    lambda_start : the first iteration's bending weight (10³).
    window : half-width of the correspondence window in normalised arc length (0.15).
    huber_mm : None for uniform weights, or the Huber threshold (e.g. 5 mm): samples further
        than it from their correspondence are down-weighted by ``huber_mm / distance``.
    resample : resample S_d to n samples uniform in arc length (as §9.3 prescribes).

    Returns
    -------
    :class:`CurveICP`; ``points[:, 0]`` is ``target[:, 0]`` (the root on S_c's root).
    """
    src = np.asarray(source, dtype=np.float64)
    tgt = np.asarray(target, dtype=np.float64)
    if src.ndim != 3 or tgt.ndim != 3 or src.shape[0] != tgt.shape[0]:
        raise ValueError(f"icp: source {src.shape} and target {tgt.shape} must be (C, n, 3)")
    if src.shape[1] < 2 or tgt.shape[1] < 2 or iterations < 1:
        raise ValueError("icp: curves need >= 2 points and iterations must be >= 1")
    c_count, n = src.shape[:2]
    src = src + (tgt[:, :1] - src[:, :1])  # the root onto S_c's root: d_0, in L's null space
    t_src, t_tgt = normalised_arc(src), normalised_arc(tgt)
    lam = np.broadcast_to(stiffness_schedule(iterations, lambda_end, lambda_start),
                          (iterations, c_count))
    bands = _bending_bands(n)
    y = src.copy()
    corr = np.empty_like(src)
    dist = np.empty(src.shape[:2])
    history = np.empty((c_count, iterations + 1))
    for k in range(iterations + 1):
        closest_on_polylines(y, t_src, tgt, t_tgt, float(window), corr, dist)
        history[:, k] = dist.mean(axis=1)
        if k < iterations:
            y = src + _fit_step(src, corr, dist, np.ascontiguousarray(lam[k]), bands, huber_mm)
    out = resample_fixed(y, n) if resample else y.astype(np.float32)
    return CurveICP(points=out, mean_distance=history)
