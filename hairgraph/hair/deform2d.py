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
iteration solves the right-hand sides of all strands (both coordinates) in one batched call:
a banded Cholesky substitution vectorised over strands (``solver="cholesky"``, default), a
dense pre-inverse and one GEMM (``"inverse"``), or LAPACK's banded solve (``"lapack"``).
Positions are kept as (n, S, 2) so that the midpoints are one (n−1)·S × 2 query for the map
and the right-hand sides one (n−1) × 2S matrix.

The new (u, v) are lifted back to 3D at each sample's camera depth from before the stage
(§7.5), so depths are unchanged and 3D segment lengths may change; the root keeps its exact
3D position. Strands that may not move keep their points bit for bit.

Cost per iteration at the paper's size (10,000 strands × 100 samples, 1024² map, 2 shared
cores, best of 10; ``benchmarks/deform2d.py``): the map lookup ``sample_orientation`` ≈ 95 ms
(cv2.remap ≈ 21 ms of it, the rest its arctan2/mod conversion of the double angle to θ),
cos/sin 8 ms, midpoints and δ 3 ms, right-hand side 11 ms, solve 6 ms with the banded
substitution (GEMM with the pre-inverse 35–50 ms; LAPACK's ``cho_solve_banded`` 13–60 ms).
The midpoints, δ and the right-hand side are compiled loops (one pass over the samples): the
same arithmetic in numpy took 65–78 ms, about 25 passes over 4–8 MB temporaries.

Convergence: the proximal term Σ‖p_i − p̄_i‖² makes a rigid turn of a whole strand slow (its
rate per iteration is about α₁ / (α₁ + n²/3) for n samples), while local turns align within a
few iterations; so 100 iterations straighten waves along the flow on 100-sample strands but
only partly turn a strand that starts across it (tests/test_deform2d.py shows both).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from numba import njit

from hairgraph.hair.camera import Camera
from hairgraph.hair.orientation2d import sample_orientation

ANCHORS = ("iteration", "initial")
SOLVERS = ("cholesky", "inverse", "lapack")

_BLOCK = 256  # columns (strands) per block of the compiled loops: a block stays in cache


# ----------------------------------------------------------------------------------------------
# The constant system (§7.2)
# ----------------------------------------------------------------------------------------------


def system_matrix(n: int, alpha_orientation: float, alpha_curvature: float) -> np.ndarray:
    """A = I + α₁ DᵀD + α₂ LᵀL of Eq. 6 for one strand of ``n`` samples (§7.2).

    D is the (n−1)×n forward-difference matrix, L the (n−2)×n second-difference matrix.

    Returns
    -------
    (n, n) float64, symmetric positive definite, pentadiagonal.
    """
    if n < 2:
        raise ValueError(f"system_matrix: a strand needs at least 2 samples, got {n}")
    eye = np.eye(n)
    d = np.diff(eye, axis=0)
    lap = np.diff(eye, n=2, axis=0)
    return eye + alpha_orientation * (d.T @ d) + alpha_curvature * (lap.T @ lap)


class FixedRootSystem:
    """Eq. 6's matrix with the root eliminated, factored once, solving many strands at once.

    Parameters
    ----------
    n : samples per strand (>= 2); the unknowns are samples 1..n−1.
    alpha_orientation, alpha_curvature : α₁, α₂ (>= 0).
    solver : ``"cholesky"`` (banded factor once, numba substitution vectorised over columns),
        ``"inverse"`` (A_f⁻¹ once, one GEMM per solve) or ``"lapack"``
        (``scipy.linalg.cho_solve_banded``).

    Attributes
    ----------
    coupling : (n−1,) float64, A[1:, 0]: the right-hand side loses ``coupling[j] · p_0``.
    """

    def __init__(self, n: int, alpha_orientation: float, alpha_curvature: float,
                 solver: str = "cholesky") -> None:
        if solver not in SOLVERS:
            raise ValueError(f"FixedRootSystem: solver must be one of {SOLVERS}, got {solver!r}")
        a = system_matrix(n, alpha_orientation, alpha_curvature)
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
    0 outside the image (sample_orientation, §6.5).
    """
    points = np.asarray(points)
    theta, conf = sample_orientation(dmap, points.reshape(-1, 2))
    m = np.empty((theta.size, 2), np.float32)
    np.cos(theta, out=m[:, 0])
    np.sin(theta, out=m[:, 1])
    return m.reshape(points.shape), conf.reshape(points.shape[:-1])


@njit(cache=True, nogil=True)
def _segments(p, mid, delta, block):  # pragma: no cover - compiled
    """Midpoints mid (n−1, S, 2) float32 and mean segment lengths δ (S,) of p (n, S, 2),
    a block of strands at a time."""
    n, s = p.shape[0], p.shape[1]
    for b in range((s + block - 1) // block):
        j0, j1 = b * block, min(s, b * block + block)
        delta[j0:j1] = 0.0
        for i in range(n - 1):
            for j in range(j0, j1):
                du, dv = p[i + 1, j, 0] - p[i, j, 0], p[i + 1, j, 1] - p[i, j, 1]
                mid[i, j, 0] = p[i, j, 0] + 0.5 * du
                mid[i, j, 1] = p[i, j, 1] + 0.5 * dv
                delta[j] += np.sqrt(du * du + dv * dv)
        delta[j0:j1] /= n - 1


@njit(cache=True, nogil=True)
def _rhs_block(p, anchor, m, conf, delta, alpha, cos2_max, rhs, j0, j1):  # pragma: no cover
    """Strands j0:j1 of :func:`_assemble_rhs`."""
    n = p.shape[0]
    for i in range(n - 1):
        for j in range(j0, j1):
            ou, ov = p[i + 1, j, 0] - p[i, j, 0], p[i + 1, j, 1] - p[i, j, 1]
            mu, mv = m[i, j, 0], m[i, j, 1]
            dot = mu * ou + mv * ov
            c = min(conf[i, j], 1.0)
            if dot * dot < cos2_max * (ou * ou + ov * ov):
                c = 0.0  # the map is near-perpendicular to the segment: unreliable
            w = alpha * c * delta[j] * (1.0 if dot >= 0.0 else -1.0)
            keep = alpha * (1.0 - c)
            tu, tv = w * mu + keep * ou, w * mv + keep * ov  # α₁ M_i
            rhs[i, j, 0] = anchor[i + 1, j, 0] + tu
            rhs[i, j, 1] = anchor[i + 1, j, 1] + tv
            if i > 0:
                rhs[i - 1, j, 0] -= tu
                rhs[i - 1, j, 1] -= tv


@njit(cache=True, nogil=True)
def _assemble_rhs(p, anchor, m, conf, delta, alpha, cos2_max, rhs, block):  # pragma: no cover
    """rhs = p̄[1:] + α₁ (DᵀM)[1:] for every strand, M from §7.3 (module docstring).

    p, anchor : (n, S, 2) float64 current positions and p̄; m : (n−1, S, 2) float32 map
    orientations at the midpoints; conf : (n−1, S) float32; delta : (S,) δ per strand;
    cos2_max : cos² of the largest angle at which the map is used; rhs : (n−1, S, 2) out.
    (DᵀM)_i = M_{i−1} − M_i for i = 1..n−2 and M_{n−2} for i = n−1; a block of strands at
    a time.
    """
    s = p.shape[1]
    for b in range((s + block - 1) // block):
        _rhs_block(p, anchor, m, conf, delta, alpha, cos2_max, rhs, b * block,
                   min(s, b * block + block))


class _Flow:
    """The state of :func:`deform_projected`: positions (n, S, 2), p̄, the factored system and
    work buffers; :meth:`step` is one iteration."""

    def __init__(self, uv, alpha_orientation, alpha_curvature, anchor, max_angle_deg, solver):
        self.p = np.asarray(uv, dtype=np.float64).transpose(1, 0, 2).copy()  # (n, S, 2)
        n, s = self.p.shape[:2]
        if n < 2:
            raise ValueError(f"deform_projected: strands need at least 2 samples, got {n}")
        self.system = FixedRootSystem(n, alpha_orientation, alpha_curvature, solver)
        self.alpha = float(alpha_orientation)
        self.cos2_max = float(np.cos(np.radians(max_angle_deg)) ** 2)
        self.anchor = self.p.copy() if anchor == "initial" else self.p
        self.coupled = np.flatnonzero(self.system.coupling)
        self.shift = self.system.coupling[self.coupled, None, None] * self.p[0][None]
        self.mid = np.empty((n - 1, s, 2), np.float32)
        self.delta = np.empty(s)
        self.rhs = np.empty((n - 1, s, 2))

    def step(self, dmap: np.ndarray) -> None:
        p, n = self.p, self.p.shape[0]
        _segments(p, self.mid, self.delta, _BLOCK)
        m, conf = map_directions(dmap, self.mid)
        _assemble_rhs(p, self.anchor, m, conf, self.delta, self.alpha, self.cos2_max, self.rhs,
                      _BLOCK)
        self.rhs[self.coupled] -= self.shift  # the fixed root's column of A
        k = 2 * p.shape[1]
        self.system.solve(self.rhs.reshape(n - 1, k), out=p[1:].reshape(n - 1, k))


def deform_projected(
    uv: np.ndarray,
    dmap: np.ndarray,
    *,
    iterations: int = 100,
    alpha_orientation: float = 10.0,
    alpha_curvature: float = 10.0,
    anchor: str = "iteration",
    max_angle_deg: float = 75.0,
    solver: str = "cholesky",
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
    max_angle_deg : the map is ignored (c_i = 0) where it is further than this from the
        current segment (§7.3: 75°).
    solver : see :class:`FixedRootSystem`.
    progress : optional ``progress(fraction, status)``.

    Returns
    -------
    (S, n, 2) float64, px; the roots are exactly the input roots.
    """
    if anchor not in ANCHORS:
        raise ValueError(f"deform_projected: anchor must be one of {ANCHORS}, got {anchor!r}")
    flow = _Flow(uv, alpha_orientation, alpha_curvature, anchor, max_angle_deg, solver)
    for k in range(iterations):
        flow.step(dmap)
        if progress is not None and (k + 1) % 10 == 0:
            progress((k + 1) / iterations, f"iteration {k + 1}/{iterations}")
    return flow.p.transpose(1, 0, 2).copy()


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
