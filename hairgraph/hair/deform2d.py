"""2D deformation of strands toward the photo's orientation map (paper Eq. 6; ALGORITHMS §7).

Each strand that may move (its root is visible, §7.4) is projected to the image and its
samples p_i (px), i = 0..n-1, are moved ``iterations`` times; each iteration minimises

    E = Σ_i ‖p_i − p̄_i‖² + α₁ Σ_i ‖o_i − M_i‖² + α₂ Σ_i ‖p_{i−1} − 2p_i + p_{i+1}‖²   (Eq. 6)

with o_i = p_{i+1} − p_i, the root p_0 fixed, and the target segments M_i = δ·m̂_i built from
the map at the segment midpoints (§7.3): m̂_i the map's unit orientation with its sign chosen
to agree with the current segment, δ the strand's mean segment length, blended with the
current segment by the map's confidence c_i as ``M_i = c_i δ m̂_i + (1 − c_i) o_i``, and
c_i = 0 where the map is near-perpendicular to the segment (|m̂_i · ô_i| < cos 75° by default).
p̄ is the position at the start of the iteration (``anchor="iteration"``, the default of
§7.1) or before the first one (``anchor="initial"``).

∇E = 0 is ``A P = p̄ + α₁ Dᵀ M`` (§7.2): A = I + α₁DᵀD + α₂LᵀL is pentadiagonal, the same for
u and v and for every strand of n samples, so it is factored once (root eliminated) and every
iteration solves the right-hand sides of all strands (both coordinates) with it: a banded
Cholesky substitution vectorised over strands (``solver="cholesky"``, default), a dense
pre-inverse and one GEMM (``"inverse"``), or LAPACK's banded solve (``"lapack"``).
Positions are kept as (n, S, 2), the strands sorted along a Z-order curve of their roots
(:func:`spatial_order`), and an iteration goes through them a chunk of ``_CHUNK`` strands
at a time in two compiled passes: the map lookup at the segment midpoints
(orientation2d.sample_segment_directions: cv2.remap's interpolation, m̂ by half angles, no
arctan2), then δ, the right-hand side a row at a time with its forward substitution and the
backward substitution straight into the positions. The chunk's buffers (about 0.7 MB) are
allocated once and stay in cache; with the sorted strands the map pixels a chunk reads do
too. Strands are independent, so two threads (``threads``) take the chunks from one queue.

The new (u, v) are lifted back to 3D at each sample's camera depth from before the stage
(§7.5), so depths are unchanged and 3D segment lengths may change; the root keeps its exact
3D position. Strands that may not move keep their points bit for bit.

Cost per iteration at the paper's size (10,000 strands × 100 samples, 1024² map, 2 shared
cores; ``benchmarks/deform2d.py``, CPU ms, best of 5, one thread): the map lookup ≈ 20 (its
gather ≈ 14: 1M bilinear lookups, half of that waiting on memory), δ, right-hand side and
solve ≈ 14; one iteration ≈ 34 ms of CPU, ≈ 18 ms wall on two threads when the machine is
quiet. 100 iterations in :func:`deform_strands` take ≈ 4 s of CPU (≈ 0.3 s of it the
projection and lift); before (cv2.remap on a query grid, θ by arctan2 on strided float32,
then cos/sin and (n−1, S) temporaries per step) 100 iterations took 12.5 s of CPU, 23 s wall
at load 3.8, the lookup alone ≈ 93 ms per iteration. Sorting the strands halved the lookup
(≈ 40 ms in the benchmark's random order, where nearly every lookup misses the cache);
per-chunk passes and vectorisable row loops took δ, right-hand side and solve from ≈ 23 to
≈ 14 ms.

Convergence: the proximal term Σ‖p_i − p̄_i‖² makes a rigid turn of a whole strand slow (its
rate per iteration is about α₁ / (α₁ + n²/3) for n samples), while local turns align within a
few iterations; so 100 iterations straighten waves along the flow on 100-sample strands but
only partly turn a strand that starts across it (tests/test_deform2d.py shows both).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numba import njit

from hairgraph.hair.camera import Camera
from hairgraph.hair.orientation2d import (
    sample_directions,
    sample_orientation,
    sample_segment_directions,
)

ANCHORS = ("iteration", "initial")
SOLVERS = ("cholesky", "inverse", "lapack")

_BLOCK = 256  # columns per block of the compiled substitution: a block stays in cache
_CHUNK = 256  # strands per chunk of an iteration (64: 25 % slower; 256 to 2048 alike)
_THREADS = min(2, os.cpu_count() or 1)  # the machine's 2 cores (ALGORITHMS §0.4)


# ----------------------------------------------------------------------------------------------
# The constant system (§7.2)
# ----------------------------------------------------------------------------------------------


def system_matrix(n: int, alpha_orientation: float, alpha_curvature: float,
                  proximal: float = 1.0) -> np.ndarray:
    """A = w I + α₁ DᵀD + α₂ LᵀL of Eq. 6 for one strand of ``n`` samples (§7.2).

    D is the (n−1)×n forward-difference matrix, L the (n−2)×n second-difference matrix;
    w = ``proximal`` is the total weight of the position terms (1 in Eq. 6; 1 + τ with the
    tether τ of :func:`deform_projected`).

    Returns
    -------
    (n, n) float64, symmetric positive definite, pentadiagonal.
    """
    if n < 2:
        raise ValueError(f"system_matrix: a strand needs at least 2 samples, got {n}")
    eye = np.eye(n)
    d = np.diff(eye, axis=0)
    lap = np.diff(eye, n=2, axis=0)
    return proximal * eye + alpha_orientation * (d.T @ d) + alpha_curvature * (lap.T @ lap)


class FixedRootSystem:
    """Eq. 6's matrix with the root eliminated, factored once, solving many strands at once.

    Parameters
    ----------
    n : samples per strand (>= 2); the unknowns are samples 1..n−1.
    alpha_orientation, alpha_curvature : α₁, α₂ (>= 0).
    proximal : the weight of the position terms (see :func:`system_matrix`; > 0).
    solver : ``"cholesky"`` (banded factor once, numba substitution vectorised over columns),
        ``"inverse"`` (A_f⁻¹ once, one GEMM per solve) or ``"lapack"``
        (``scipy.linalg.cho_solve_banded``).

    Attributes
    ----------
    coupling : (n−1,) float64, A[1:, 0]: the right-hand side loses ``coupling[j] · p_0``.
    """

    def __init__(self, n: int, alpha_orientation: float, alpha_curvature: float,
                 solver: str = "cholesky", proximal: float = 1.0) -> None:
        if solver not in SOLVERS:
            raise ValueError(f"FixedRootSystem: solver must be one of {SOLVERS}, got {solver!r}")
        a = system_matrix(n, alpha_orientation, alpha_curvature, proximal)
        self.n, self.solver = n, solver
        self.coupling = a[1:, 0].copy()
        af = a[1:, 1:]
        m = n - 1
        bands = np.zeros((3, m))
        for k in range(min(3, m)):
            bands[k, : m - k] = np.diagonal(af, -k)
        self._factor = sla.cholesky_banded(bands, lower=True)  # [L_ii, L_{i+1,i}, L_{i+2,i}]
        self._inv_diag = 1.0 / self._factor[0]
        self._inverse = np.linalg.inv(af) if solver == "inverse" else None

    def solve(self, rhs: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Solve A_f X = ``rhs`` for every column.

        Parameters
        ----------
        rhs : (n−1, K) float64, one column per strand coordinate (the root's coupling
            already subtracted).
        out : optional (n−1, K) float64 array for the result (may be ``rhs`` itself except
            for ``"inverse"``).

        Returns
        -------
        (n−1, K) float64.
        """
        if self.solver == "inverse":
            return np.matmul(self._inverse, rhs, out=out)
        if self.solver == "lapack":
            x = sla.cho_solve_banded((self._factor, True), rhs, check_finite=False)
            if out is None:
                return x
            out[...] = x
            return out
        if out is None:
            out = rhs.copy()
        elif out is not rhs:
            np.copyto(out, rhs)
        _cholesky_substitute(self._factor, self._inv_diag, out, _BLOCK)
        return out


@njit(cache=True, nogil=True)
def _forward(f, inv_d, x, j0, j1):  # pragma: no cover - compiled
    """In place on columns j0:j1 of x: solve L y = x (L lower banded, bandwidth 2)."""
    m = x.shape[0]
    for j in range(j0, j1):
        x[0, j] *= inv_d[0]
    if m > 1:
        for j in range(j0, j1):
            x[1, j] = (x[1, j] - f[1, 0] * x[0, j]) * inv_d[1]
    for i in range(2, m):
        l1, l2, d = f[1, i - 1], f[2, i - 2], inv_d[i]
        for j in range(j0, j1):
            x[i, j] = (x[i, j] - l1 * x[i - 1, j] - l2 * x[i - 2, j]) * d


@njit(cache=True, nogil=True)
def _backward(f, inv_d, x, j0, j1):  # pragma: no cover - compiled
    """In place on columns j0:j1 of x: solve Lᵀ z = x."""
    m = x.shape[0]
    for j in range(j0, j1):
        x[m - 1, j] *= inv_d[m - 1]
    if m > 1:
        i = m - 2
        for j in range(j0, j1):
            x[i, j] = (x[i, j] - f[1, i] * x[i + 1, j]) * inv_d[i]
    for i in range(m - 3, -1, -1):
        l1, l2, d = f[1, i], f[2, i], inv_d[i]
        for j in range(j0, j1):
            x[i, j] = (x[i, j] - l1 * x[i + 1, j] - l2 * x[i + 2, j]) * d


@njit(cache=True, nogil=True)
def _cholesky_substitute(f, inv_d, x, block):  # pragma: no cover - compiled
    """In place: x ← A⁻¹ x for A = L Lᵀ, a block of columns at a time (stays in cache)."""
    k = x.shape[1]
    for b in range((k + block - 1) // block):
        j0 = b * block
        j1 = min(k, j0 + block)
        _forward(f, inv_d, x, j0, j1)
        _backward(f, inv_d, x, j0, j1)


# ----------------------------------------------------------------------------------------------
# Targets from the map (§7.3) and the iterations (§7.1)
# ----------------------------------------------------------------------------------------------


def map_directions(dmap: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The map's unit orientation m̂ = (cos θ, sin θ) and confidence at pixel positions.

    Parameters
    ----------
    dmap : (H, W, 2) double-angle map conf·(cos 2θ, sin 2θ) (orientation2d.double_angle).
    points : (..., 2) float, px.

    Returns
    -------
    m : (..., 2) float32 unit vectors (sign arbitrary: θ ∈ [0, π)); conf : (...,) float32,
    0 outside the image (orientation2d.sample_directions, §6.5).
    """
    points = np.asarray(points)
    m, conf = sample_directions(dmap, points.reshape(-1, 2))
    return m.reshape(points.shape), conf.reshape(points.shape[:-1])


# The kernels below index rows taken as views (2K values of a chunk: (u, v) per strand) with
# range() counters: numba then knows the indices are non-negative and LLVM vectorises the
# loops (indexing p[i, j0 + j] directly kept them scalar, about twice as slow).


@njit(cache=True, nogil=True, inline="always")
def _rows(p, i, j0, k):  # pragma: no cover - compiled
    """Row i of the strands j0 : j0 + K of p (n, S, 2) C-contiguous: (2K,) (u, v) pairs."""
    return p.reshape(p.shape[0], 2 * p.shape[1])[i, 2 * j0 : 2 * (j0 + k)]


@njit(cache=True, nogil=True)
def _mean_lengths(p, delta, j0):  # pragma: no cover - compiled
    """delta (K,) ← the mean segment length δ of strands j0 : j0 + K of p (n, S, 2)."""
    n, k = p.shape[0], delta.shape[0]
    delta[:] = 0.0
    for i in range(n - 1):
        a, b = _rows(p, i, j0, k), _rows(p, i + 1, j0, k)
        for j in range(k):
            du, dv = b[2 * j] - a[2 * j], b[2 * j + 1] - a[2 * j + 1]
            delta[j] += np.sqrt(du * du + dv * dv)
    delta /= n - 1


@njit(cache=True, nogil=True)
def _targets(p, m, conf, delta, alpha, cos2_max, i, j0, t):  # pragma: no cover - compiled
    """t (2K,) ← α₁ M_i as (u, v) pairs, segment i's target (§7.3, module docstring) for
    strands j0 : j0 + K: m (2, n−1, K) float32 the map's m̂ at the midpoints, conf (n−1, K)
    float32, delta (K,) δ, cos2_max the cos² of the largest angle at which the map is used."""
    k = delta.shape[0]
    a, b = _rows(p, i, j0, k), _rows(p, i + 1, j0, k)
    mu, mv, cc = m[0, i], m[1, i], conf[i]
    for j in range(k):
        ou, ov = b[2 * j] - a[2 * j], b[2 * j + 1] - a[2 * j + 1]
        dot = mu[j] * ou + mv[j] * ov
        c = min(cc[j], 1.0)
        if dot * dot < cos2_max * (ou * ou + ov * ov):
            c = 0.0  # the map is near-perpendicular to the segment: unreliable
        w = alpha * c * delta[j] * (1.0 if dot >= 0.0 else -1.0)
        keep = alpha * (1.0 - c)
        t[2 * j], t[2 * j + 1] = w * mu[j] + keep * ou, w * mv[j] + keep * ov


@njit(cache=True, nogil=True)
def _finish_row(p, coupling, factor, inv_d, x, r, j0, solve):  # pragma: no cover - compiled
    """Row r of the right-hand side x (n−1, 2K) of strands j0 : j0 + K is complete: it loses
    A[r+1, 0] · p_0 (the fixed root's column of A) and, if ``solve``, takes its step of the
    forward substitution L y = x (rows < r are done)."""
    a, width, row = coupling[r], x.shape[1], x[r]
    if a != 0.0:
        root = _rows(p, 0, j0, width // 2)
        for c in range(width):
            row[c] -= a * root[c]
    if not solve:
        return
    d = inv_d[r]
    if r == 0:
        for c in range(width):
            row[c] *= d
    elif r == 1:
        l1, y1 = factor[1, 0], x[0]
        for c in range(width):
            row[c] = (row[c] - l1 * y1[c]) * d
    else:
        l1, l2, y1, y2 = factor[1, r - 1], factor[2, r - 2], x[r - 1], x[r - 2]
        for c in range(width):
            row[c] = (row[c] - l1 * y1[c] - l2 * y2[c]) * d


@njit(cache=True, nogil=True)
def _backward_into(factor, inv_d, y, p, j0):  # pragma: no cover - compiled
    """p[1:, j0 : j0 + K] ← z solving Lᵀ z = y (y (n−1, 2K), the forward substitution's)."""
    m, width = y.shape[0], y.shape[1]
    k = width // 2
    z, yi, d = _rows(p, m, j0, k), y[m - 1], inv_d[m - 1]
    for c in range(width):
        z[c] = yi[c] * d
    if m > 1:
        z, z1, yi = _rows(p, m - 1, j0, k), z, y[m - 2]
        l1, d = factor[1, m - 2], inv_d[m - 2]
        for c in range(width):
            z[c] = (yi[c] - l1 * z1[c]) * d
    for i in range(m - 3, -1, -1):
        z, z1, z2, yi = _rows(p, i + 1, j0, k), _rows(p, i + 2, j0, k), _rows(p, i + 3, j0, k), y[i]
        l1, l2, d = factor[1, i], factor[2, i], inv_d[i]
        for c in range(width):
            z[c] = (yi[c] - l1 * z1[c] - l2 * z2[c]) * d


@njit(cache=True, nogil=True)
def _targets_and_solve(p, anchor, weights, m, conf, delta, alpha, cos2_max, coupling, factor,
                       inv_d, rhs, t, j0, solve):  # pragma: no cover - compiled
    """One iteration of the K strands j0 : j0 + K after the map lookup (m, conf): δ, the
    right-hand side rhs (n−1, K, 2) = w_p p[1:] + w_a anchor[1:] + α₁ (DᵀM)[1:] − A[1:, 0] p_0
    (``weights`` = (w_p, w_a), the position terms' weights on the current and the initial
    positions) built a row at a
    time from the targets of two consecutive segments (t (2, 2K) work buffer), each row
    forward-substituted as soon as it is complete and, if ``solve``, the backward
    substitution written into ``p[1:, j0 : j0 + K]`` (banded Cholesky, §7.2). Without
    ``solve`` rhs is left as the right-hand side. (DᵀM)_i = M_{i−1} − M_i for i = 1..n−2
    and M_{n−2} for i = n−1; m, conf, delta, rhs, t are the chunk's own buffers."""
    n, k = p.shape[0], delta.shape[0]
    x = rhs.reshape(n - 1, 2 * k)
    _mean_lengths(p, delta, j0)
    wp, wa = weights[0], weights[1]
    prev, cur = t[0], t[1]
    _targets(p, m, conf, delta, alpha, cos2_max, 0, j0, prev)
    for i in range(1, n - 1):
        _targets(p, m, conf, delta, alpha, cos2_max, i, j0, cur)
        row, now, bar = x[i - 1], _rows(p, i, j0, k), _rows(anchor, i, j0, k)
        for c in range(2 * k):
            row[c] = wp * now[c] + wa * bar[c] + prev[c] - cur[c]
        _finish_row(p, coupling, factor, inv_d, x, i - 1, j0, solve)
        prev, cur = cur, prev
    row, now, bar = x[n - 2], _rows(p, n - 1, j0, k), _rows(anchor, n - 1, j0, k)
    for c in range(2 * k):
        row[c] = wp * now[c] + wa * bar[c] + prev[c]
    _finish_row(p, coupling, factor, inv_d, x, n - 2, j0, solve)
    if solve:
        _backward_into(factor, inv_d, x, p, j0)


def _spread_bits(x: np.ndarray) -> np.ndarray:
    """The 16 low bits of x (uint64) moved to the even bit positions."""
    x = x & 0xFFFF
    for shift, mask in ((8, 0x00FF00FF), (4, 0x0F0F0F0F), (2, 0x33333333), (1, 0x55555555)):
        x = (x | (x << np.uint64(shift))) & np.uint64(mask)
    return x


def spatial_order(points: np.ndarray, cell: float = 4.0) -> np.ndarray:
    """(S,) int64 permutation of points (S, 2) (px) along a Z-order (Morton) curve of
    ``cell``-px cells: consecutive indices are near each other in the image.

    Deform2D visits the strands in this order of their roots, so that a chunk of strands
    covers a compact part of the map and its pixels stay in cache between the strands that
    cross them (at 10,000 strands × 100 samples on a 1024² map this halves the lookup's
    time; strands are independent, so the result does not change).
    """
    q = np.clip(np.nan_to_num(np.asarray(points, np.float64) / cell), 0, 65535)
    q = q.astype(np.uint64)
    return np.argsort(_spread_bits(q[:, 0]) | (_spread_bits(q[:, 1]) << np.uint64(1)),
                      kind="stable")


class _Buffers:
    """Work buffers of one thread: a chunk's map samples, δ, right-hand side and targets."""

    def __init__(self, width: int, n: int) -> None:
        self.m = np.empty(2 * (n - 1) * width, np.float32)
        self.conf = np.empty((n - 1) * width, np.float32)
        self.delta = np.empty(width)
        self.rhs = np.empty((n - 1) * width * 2)
        self.targets = np.empty(2 * width * 2)

    def views(self, k: int, n: int) -> tuple[np.ndarray, ...]:
        """The buffers shaped for a chunk of k strands (C-contiguous prefixes)."""
        return (self.m[: 2 * (n - 1) * k].reshape(2, n - 1, k),
                self.conf[: (n - 1) * k].reshape(n - 1, k), self.delta[:k],
                self.rhs[: (n - 1) * k * 2].reshape(n - 1, k, 2),
                self.targets[: 4 * k].reshape(2, 2 * k))


class _Flow:
    """The state of :func:`deform_projected`: positions (n, S, 2) in :func:`spatial_order` of
    the roots, p̄, the factored system and work buffers (allocated once); :meth:`step` is
    one iteration.

    An iteration goes through the strands ``_CHUNK`` at a time, each chunk in two compiled
    passes while its rows are in cache: the map at the segment midpoints
    (orientation2d.sample_segment_directions), then δ, the right-hand side and the banded
    Cholesky solve (the other solvers collect the right-hand sides and solve once after the
    chunks). Strands are independent, so ``threads`` threads take the chunks from one queue
    (the kernels release the GIL; a thread the shared machine holds back only delays its own
    chunk); results do not depend on ``threads``.
    """

    def __init__(self, uv, dmap, alpha_orientation, alpha_curvature, anchor, tether,
                 max_angle_deg, solver, threads):
        uv = np.asarray(uv, dtype=np.float64)
        if uv.ndim != 3 or uv.shape[2] != 2:
            raise ValueError(f"deform_projected: uv must be (S, n, 2), got {uv.shape}")
        if uv.shape[1] < 2:
            raise ValueError(f"deform_projected: strands need at least 2 samples, got "
                             f"{uv.shape[1]}")
        self.order = spatial_order(uv[:, 0])
        self.p = uv[self.order].transpose(1, 0, 2).copy()  # (n, S, 2)
        n, s = self.p.shape[:2]
        self.dmap = np.ascontiguousarray(dmap, dtype=np.float32)
        if self.dmap.ndim != 3 or self.dmap.shape[2] != 2:
            raise ValueError(f"deform_projected: dmap must be (H, W, 2), got {self.dmap.shape}")
        self.system = FixedRootSystem(n, alpha_orientation, alpha_curvature, solver,
                                      proximal=1.0 + tether)
        self.alpha = float(alpha_orientation)
        self.cos2_max = float(np.cos(np.radians(max_angle_deg)) ** 2)
        # weights of the current and the initial positions in the right-hand side
        self.weights = np.array([1.0, tether] if anchor == "iteration" else [0.0, 1.0 + tether])
        self.initial = self.p.copy()
        self.rhs = None if solver == "cholesky" else np.empty((n - 1, s, 2))
        self.chunks = [(j0, min(s, j0 + _CHUNK) - j0) for j0 in range(0, s, _CHUNK)]
        width = min(_CHUNK, s)
        self.buffers = [_Buffers(width, n) for _ in range(max(1, min(threads, len(self.chunks))))]

    def _work(self, buffers: _Buffers, queue: Iterator[tuple[int, int]]) -> None:
        """Chunks (first strand, count) from ``queue`` until it is empty, one iteration each."""
        p, system, n = self.p, self.system, self.p.shape[0]
        for j0, k in queue:
            m, conf, delta, rhs, targets = buffers.views(k, n)
            sample_segment_directions(self.dmap, p, m, conf, j0)
            _targets_and_solve(p, self.initial, self.weights, m, conf, delta, self.alpha,
                               self.cos2_max, system.coupling, system._factor,
                               system._inv_diag, rhs, targets, j0, self.rhs is None)
            if self.rhs is not None:
                self.rhs[:, j0 : j0 + k] = rhs

    def step(self, pool: ThreadPoolExecutor | None) -> None:
        queue = iter(self.chunks)  # next() on a list iterator is atomic under the GIL
        if pool is None or len(self.buffers) == 1:
            self._work(self.buffers[0], queue)
        else:
            list(pool.map(self._work, self.buffers, [queue] * len(self.buffers)))
        if self.rhs is not None:
            n, k = self.p.shape[0], 2 * self.p.shape[1]
            self.system.solve(self.rhs.reshape(n - 1, k), out=self.p[1:].reshape(n - 1, k))

    def result(self) -> np.ndarray:
        """(S, n, 2) float64 positions in the input's strand order."""
        out = np.empty((self.p.shape[1],) + (self.p.shape[0], 2))
        out[self.order] = self.p.transpose(1, 0, 2)
        return out


def deform_projected(
    uv: np.ndarray,
    dmap: np.ndarray,
    *,
    iterations: int = 100,
    alpha_orientation: float = 10.0,
    alpha_curvature: float = 10.0,
    anchor: str = "iteration",
    tether: float = 0.0,
    max_angle_deg: float = 75.0,
    solver: str = "cholesky",
    threads: int = _THREADS,
    progress: Callable[[float, str], None] | None = None,
) -> np.ndarray:
    """Move projected strands toward the map: ``iterations`` minimisations of Eq. 6 (§7).

    Parameters
    ----------
    uv : (S, n, 2) float, px, root first; every strand moves (select them beforehand).
    dmap : (H, W, 2) double-angle map conf·(cos 2θ, sin 2θ); 0 confidence outside the image.
    iterations : number of solves (the paper: 100).
    alpha_orientation, alpha_curvature : α₁, α₂ (the paper: 10 and 10).
    anchor : ``"iteration"``: p̄ is the position at the start of each iteration;
        ``"initial"``: p̄ is the position before the first one.
    tether : τ >= 0, the weight of an extra term τ Σ_i ‖p_i − p_i⁽⁰⁾‖² toward the positions
        before the first iteration (0: Eq. 6 as the paper writes it). With the per-iteration
        p̄ nothing else holds a strand near where it started, so where the map's flow
        disagrees with the strand's course the strand drifts across the image and strands
        gather (on the demo photo 100 iterations left 9,000 more px of the hair mask
        uncovered); the tether bounds that drift while local turns still align.
    max_angle_deg : the map is ignored (c_i = 0) where it is further than this from the
        current segment (§7.3: 75°).
    solver : see :class:`FixedRootSystem`.
    threads : threads sharing the strands of each iteration (default: 2 cores); the result
        does not depend on it.
    progress : optional ``progress(fraction, status)``.

    Returns
    -------
    (S, n, 2) float64, px; the roots are exactly the input roots.
    """
    if anchor not in ANCHORS:
        raise ValueError(f"deform_projected: anchor must be one of {ANCHORS}, got {anchor!r}")
    if threads < 1:
        raise ValueError(f"deform_projected: threads must be >= 1, got {threads}")
    if not tether >= 0.0:
        raise ValueError(f"deform_projected: tether must be >= 0, got {tether}")
    flow = _Flow(uv, dmap, alpha_orientation, alpha_curvature, anchor, tether, max_angle_deg,
                 solver, threads)
    with ThreadPoolExecutor(len(flow.buffers)) as pool:
        for k in range(iterations):
            flow.step(pool)
            if progress is not None and (k + 1) % 10 == 0:
                progress((k + 1) / iterations, f"iteration {k + 1}/{iterations}")
    return flow.result()


# ----------------------------------------------------------------------------------------------
# Strands in 3D: project, deform, lift (§7.5)
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Deformation:
    """Result of :func:`deform_strands`.

    Attributes
    ----------
    points : (S, n, 3) float32, mm, frame H; the strands that did not move are the input's.
    deformed : (S,) bool, the strand was deformed (it could move and projects to finite
        pixels).
    """

    points: np.ndarray
    deformed: np.ndarray


def deform_strands(
    points: np.ndarray,
    camera: Camera,
    dmap: np.ndarray,
    movable: np.ndarray,
    **settings,
) -> Deformation:
    """Deform the ``movable`` strands in the image and lift them back to 3D (§7, §7.5).

    Each strand is projected, deformed by :func:`deform_projected` together with the other
    movable strands, and each sample is back-projected at its own camera depth from before
    the stage (so depths are unchanged; 3D lengths may change). The root keeps its exact
    3D position.

    Parameters
    ----------
    points : (S, n, 3) float, mm, frame H, root first.
    camera : the photo's camera (the map's pixels).
    dmap : (H, W, 2) double-angle orientation map of the camera's image.
    movable : (S,) bool, strands allowed to move: visible roots (§7.4) of valid strands.
        Padded strands (``valid`` False) must not be movable.
    **settings : keyword arguments of :func:`deform_projected`.

    Returns
    -------
    :class:`Deformation`.
    """
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 3 or x.shape[2] != 3:
        raise ValueError(f"deform_strands: points must be (S, n, 3), got {x.shape}")
    movable = np.asarray(movable, dtype=bool)
    if movable.shape != x.shape[:1]:
        raise ValueError(f"deform_strands: movable must be ({x.shape[0]},), got {movable.shape}")
    out = np.array(points, dtype=np.float32)
    idx = np.flatnonzero(movable)
    uv, depth = camera.project(x[idx])
    finite = np.isfinite(uv).all(axis=(1, 2))
    idx, uv, depth = idx[finite], uv[finite], depth[finite]
    if idx.size:
        lifted = camera.unproject(deform_projected(uv, dmap, **settings), depth)
        lifted[:, 0] = x[idx, 0]
        out[idx] = lifted
    deformed = np.zeros(x.shape[0], dtype=bool)
    deformed[idx] = True
    return Deformation(points=out, deformed=deformed)


def mean_orientation_error(uv: np.ndarray, dmap: np.ndarray) -> float:
    """Confidence-weighted mean angle (degrees, in [0, 90]) between projected segments and
    the map at their midpoints; NaN when no segment meets the map.

    Parameters
    ----------
    uv : (S, n, 2) float, px.
    dmap : (H, W, 2) double-angle map.
    """
    uv = np.asarray(uv, dtype=np.float64)
    o = np.diff(uv, axis=1)
    theta, conf = sample_orientation(dmap, (uv[:, :-1] + 0.5 * o).reshape(-1, 2))
    seg = np.mod(np.arctan2(o[..., 1], o[..., 0]).reshape(-1) - theta, np.pi)
    angle = np.degrees(np.minimum(seg, np.pi - seg))
    conf = conf * (np.hypot(o[..., 0], o[..., 1]).reshape(-1) > 0)
    total = float(conf.sum(dtype=np.float64))
    return float(np.dot(angle, conf) / total) if total > 0 else float("nan")
