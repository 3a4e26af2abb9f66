"""Multi-label MRF of the hairstyle combination (ALGORITHMS.md §4.1-§4.4): sites and edges,
the energy of Eq. 3-5 and a vectorised α-expansion on OR-Tools' max-flow.

Sites are the voxels of ⋃_k dilate(occ_k, 2 voxels) minus the head interior, numbered in C
order of the grid; edges are the 6-neighbour pairs ``(p, q)`` with ``p < q``.

Energy (Eq. 3)::

    E(l) = sum_p E_d(p, l_p) + pair_factor * sum_{(p, q) edge} E_s(p, q, l_p, l_q)

with Eq. 5: ``E_s = c_same`` (0) when ``l_p == l_q``, ``c_compatible`` (5) when
``F_{l_p}(g_p) . F_{l_q}(g_q) > tau`` (0.7) and ``c_incompatible`` (100) otherwise. The dot is
signed by default (directed fields, §4.2) and compares label l_p's field at g_p with label
l_q's field at g_q (the paper's form, symmetric in the two ends). Reading of the sum: Eq. 3
sums over ordered neighbour pairs (i, j in N(i)), which counts each unordered edge twice;
``pair_factor=1`` (default) counts each unordered edge once, ``pair_factor=2`` is the literal
ordered-pairs reading (costs 0 / 10 / 200 per edge).

Eq. 5 is not a metric, so an expansion move can be non-submodular (A > B + C). The move is
built with the truncation A <- min(A, B + C) (Rother et al. 2005); the true Eq. 3 energy of
the result is evaluated and the move is kept only if it lowers the energy, which keeps the
iteration monotone (§4.3).

Speed (the paper's 2 mm scale, 2 cores). The passes over every site or edge (E_d, the move
terms, Eq. 3 and its change) are compiled loops (:mod:`hairgraph.hair.mrf_kernels`) with the
numpy arithmetic, so their results are the numpy ones bit for bit. A move's graph holds only
its active sites; its min cut is warm-started from the label's previous max flow
(:class:`ExpansionFlows`) and is the minimal minimum cut whatever the flow, so the labels do
not depend on the warm start. Measured on the demo's 2 mm band (1.06M sites, 3.0M edges, 5
labels, 10 moves): max flow 2.3-2.8 s, the rest of the moves 0.5 s.
"""

from __future__ import annotations

import contextlib
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from ortools.graph.python import max_flow
from scipy.spatial import cKDTree

from hairgraph.hair import mrf_kernels as kernels
from hairgraph.hair.morphology import dilate_ball

__all__ = [
    "BinaryMove",
    "ExpansionFlows",
    "ExpansionReport",
    "MRFProblem",
    "Seconds",
    "SiteGraph",
    "Smoothness",
    "alpha_expansion",
    "build_sites",
    "data_costs",
    "grid_edges",
    "min_cut",
    "solve_binary",
    "strand_distance",
    "voronoi_labels",
]


# ---------------------------------------------------------------------------------------------
# Sites and edges (§4.1)
# ---------------------------------------------------------------------------------------------


@dataclass(eq=False)
class SiteGraph:
    """MRF sites on a grid and their 6-neighbour edges.

    Attributes
    ----------
    site_ijk : (N, 3) int32 voxel indices of the sites, in C order of the grid.
    site_id : (Nx, Ny, Nz) int32, the site number of each voxel, -1 for non-sites.
    edges : (E, 2) int64 pairs (p, q) of 6-neighbour sites, p < q.
    """

    site_ijk: np.ndarray
    site_id: np.ndarray
    edges: np.ndarray

    @property
    def n_sites(self) -> int:
        return int(self.site_ijk.shape[0])

    @property
    def flat(self) -> np.ndarray:
        """(N,) int64: the sites' indices into the flattened (C order) grid."""
        return np.ravel_multi_index(tuple(self.site_ijk.T), self.site_id.shape)

    @classmethod
    def from_mask(cls, mask: np.ndarray) -> SiteGraph:
        """Sites = the True voxels of a (Nx, Ny, Nz) bool mask."""
        mask = np.asarray(mask, dtype=bool)
        flat = np.flatnonzero(mask)
        site_id = np.full(mask.shape, -1, dtype=np.int32)
        site_id.reshape(-1)[flat] = np.arange(flat.size, dtype=np.int32)
        ijk = np.stack(np.unravel_index(flat, mask.shape), axis=1).astype(np.int32)
        return cls(ijk, site_id, kernels.grid_edges(site_id, ijk))


def build_sites(
    occupancies: np.ndarray,
    head_inside: np.ndarray | None = None,
    dilate_vox: float = 2.0,
) -> SiteGraph:
    """Sites of §4.1: ⋃_k dilate(occ_k, ``dilate_vox``) minus the head interior.

    Parameters
    ----------
    occupancies : (K, Nx, Ny, Nz) bool, the labels' hair volumes on one grid.
    head_inside : (Nx, Ny, Nz) bool or None.
    dilate_vox : radius of the Euclidean ball of the dilation, voxels (0: none).

    Returns
    -------
    SiteGraph.
    """
    occ = np.asarray(occupancies, dtype=bool)
    if occ.ndim != 4:
        raise ValueError(f"build_sites: occupancies must be (K, Nx, Ny, Nz), got {occ.shape}")
    union = occ.any(axis=0)
    if dilate_vox >= 1:
        union = dilate_ball(union, dilate_vox)
    if head_inside is not None:
        if np.shape(head_inside) != union.shape:
            raise ValueError(
                f"build_sites: head_inside has shape {np.shape(head_inside)}, want {union.shape}"
            )
        union &= ~np.asarray(head_inside, dtype=bool)
    return SiteGraph.from_mask(union)


def grid_edges(site_id: np.ndarray) -> np.ndarray:
    """(E, 2) int64 6-neighbour site pairs (p, q) = (site_id[g], site_id[g + e_axis]) of a
    site-id volume (-1 = no site); grouped by axis (x, y, z), C order of g within each
    group (p < q when the sites are numbered in C order)."""
    site_id = np.ascontiguousarray(site_id, dtype=np.int32)
    ijk = np.stack(np.nonzero(site_id >= 0), axis=1).astype(np.int32)
    return kernels.grid_edges(site_id, ijk)


def data_costs(
    strand_samples,
    centres: np.ndarray,
    d_max: float | None = None,
    scale: float = 1.0,
    workers: int = 2,
    mask: np.ndarray | None = None,
    fill: float = 0.0,
) -> np.ndarray:
    """Data term of Eq. 4: E_d(g, l) = scale * min_j ||g - s_j|| over the label's strand
    samples (exact to the samples).

    Parameters
    ----------
    strand_samples : sequence of K arrays (n_k, 3) float, mm (each label's strand, n = 100),
        or a float for a label whose distance is that constant (mm) at every site.
    centres : (N, 3) float, mm; the site centres.
    d_max : optional cap of the distance, mm (applied before ``scale``).
    scale : the grid factor h / 2 mm (§4.2 grid scaling; 1 on the 2 mm grid).
    workers : threads of the distance search.
    mask : optional (N, K) bool; only the True entries are computed, the others get ``fill``.

    Returns
    -------
    (N, K) float64.
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    out = np.full((centres.shape[0], len(strand_samples)), fill, dtype=np.float64)
    for k, samples in enumerate(strand_samples):
        rows = slice(None) if mask is None else mask[:, k]
        out[rows, k] = strand_distance(samples, centres[rows], d_max, workers) * scale
    return out


_ALL = np.zeros(0, dtype=bool)  # the kernels' "no mask"

#: Strands of at most this many samples are searched by brute force (compiled: 1M sites x
#: 100 samples in 0.12 s on one thread, 5-9x faster than cKDTree with 2 workers; the same
#: float64 result).
BRUTE_FORCE_SAMPLES = 256
#: Points per thread of the brute-force search (fewer: one thread).
POINTS_PER_THREAD = 100_000


def _nearest_distance(points: np.ndarray, samples: np.ndarray, workers: int) -> np.ndarray:
    """kernels.nearest_distance on up to ``workers`` threads (the kernel releases the GIL)."""
    n = points.shape[0]
    chunks = max(1, min(workers, n // POINTS_PER_THREAD))
    if chunks == 1:
        return kernels.nearest_distance(points, samples)
    bounds = np.linspace(0, n, chunks + 1).astype(np.int64)
    with ThreadPoolExecutor(chunks) as pool:
        parts = pool.map(lambda a, b: kernels.nearest_distance(points[a:b], samples),
                         bounds[:-1], bounds[1:])
        return np.concatenate(list(parts))


def strand_distance(samples, points: np.ndarray, d_max: float | None = None, workers: int = 2):
    """(N,) float64: min(min_j ||g - s_j||, d_max) from each point (N, 3) mm to one strand's
    samples (n, 3) mm (Eq. 4 before the grid scale). A scalar ``samples`` is a label with no
    strand whose distance is that constant everywhere (mm; Combine's fallback label)."""
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    bound = np.inf if d_max is None else float(d_max)
    if np.ndim(samples) == 0:
        return np.full(points.shape[0], min(float(samples), bound))
    pts = np.ascontiguousarray(samples, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise ValueError("data_costs: a label has no strand samples")
    if pts.shape[0] <= BRUTE_FORCE_SAMPLES:
        dist = _nearest_distance(points, pts, workers)
    else:
        dist, _ = cKDTree(pts).query(points, distance_upper_bound=bound, workers=workers)
    return np.minimum(dist, bound)


# ---------------------------------------------------------------------------------------------
# Energy (§4.2)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Smoothness:
    """Parameters of Eq. 5 and of the edge reading of Eq. 3.

    costs : (same label, compatible, incompatible) = (0, 5, 100) [paper].
    tau : compatibility threshold on the dot product, 0.7 [paper].
    signed : signed dot (directed fields, default) or |dot| (line fields).
    pair_factor : 1 = each unordered edge once; 2 = Eq. 3's literal sum over ordered pairs.
    """

    costs: tuple[float, float, float] = (0.0, 5.0, 100.0)
    tau: float = 0.7
    signed: bool = True
    pair_factor: float = 1.0


@dataclass(eq=False)
class MRFProblem:
    """An instance of Eq. 3 on N sites and K labels.

    Attributes
    ----------
    unary : (N, K) float64 data costs E_d (plus any folded pairwise costs).
    fields : (K, N, 3) float32, label k's field at site p (unit vectors or zeros).
    edges : (E, 2) int64 pairs (p, q).
    smooth : Smoothness parameters.
    allowed : optional (N, K) bool; the expansion moves never give a site a label it does
        not allow (use it for labels ruled out at a site: their moves then stay local).
    """

    unary: np.ndarray
    fields: np.ndarray
    edges: np.ndarray
    smooth: Smoothness = field(default_factory=Smoothness)
    allowed: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.unary = np.ascontiguousarray(self.unary, dtype=np.float64)
        self.fields = np.ascontiguousarray(self.fields, dtype=np.float32)
        self.edges = np.asarray(self.edges, dtype=np.int64).reshape(-1, 2)
        n, k = self.unary.shape
        if self.fields.shape != (k, n, 3):
            raise ValueError(f"MRFProblem: fields {self.fields.shape}, want {(k, n, 3)}")
        if self.allowed is not None:
            self.allowed = np.asarray(self.allowed, dtype=bool)
            if self.allowed.shape != (n, k):
                raise ValueError(f"MRFProblem: allowed {self.allowed.shape}, want {(n, k)}")
        self.p = np.ascontiguousarray(self.edges[:, 0])
        self.q = np.ascontiguousarray(self.edges[:, 1])
        sm = self.smooth
        self._costs = np.array([sm.pair_factor * float(c) for c in sm.costs], dtype=np.float64)
        # the dot is float32, so is its comparison with tau (numpy's rule for a Python float)
        self._tau = np.float32(sm.tau)

    @property
    def n_sites(self) -> int:
        return int(self.unary.shape[0])

    @property
    def n_labels(self) -> int:
        return int(self.unary.shape[1])

    def pair_cost(self, la, lb, p: np.ndarray | None = None, q: np.ndarray | None = None):
        """E_s (times pair_factor) of edges (p, q) (default: all) with labels ``la`` at p and
        ``lb`` at q; each label an int or an array over the edges. (E,) float64."""
        p = self.p if p is None else p
        q = self.q if q is None else q
        flat = self.fields.reshape(-1, 3)
        n = self.n_sites
        fa = np.take(flat, np.asarray(la, dtype=np.int64) * n + p, axis=0)
        fb = np.take(flat, np.asarray(lb, dtype=np.int64) * n + q, axis=0)
        return self._cost_of_dot(np.einsum("ij,ij->i", fa, fb), la, lb)

    def undominated(self) -> np.ndarray:
        """(N, K) bool: the labels a minimiser of Eq. 3 can give each site.

        Relabelling one site p changes its edges' costs by at most deg(p) * (max V - min V)
        (deg over ``edges``; V the Eq. 5 costs times pair_factor). So a labelling that gives
        p a label l with E_d(p, l) > min_k E_d(p, k) + deg(p) (max V - min V) is lowered by
        moving p to the argmin label, and no minimiser has l at p: l is dominated there. At
        the editor's 8 mm preview (12 strokes, 35,721 sites, 13 labels) 47 % of the
        (site, label) pairs are undominated.
        """
        deg = np.bincount(self.edges.reshape(-1), minlength=self.n_sites)
        spread = float(self._costs.max() - self._costs.min())
        reach = self.unary.min(axis=1) + deg * spread
        return self.unary <= reach[:, None]

    def without_dominated(self) -> MRFProblem:
        """The same problem with :meth:`undominated` folded into ``allowed`` (its global
        minimisers are the same; the expansion moves then only reach the sites where α may
        win, so their graphs are smaller)."""
        allowed = self.undominated()
        if self.allowed is not None:
            allowed &= self.allowed
        return MRFProblem(self.unary, self.fields, self.edges, self.smooth, allowed=allowed)

    def energy(self, labels: np.ndarray) -> float:
        """Eq. 3 of a labelling (N,) int, as a float."""
        labels = np.asarray(labels, dtype=np.int64)
        data = self.unary[np.arange(self.n_sites), labels].sum()
        return float(data + self._pair_sum(labels, self.p, self.q))

    def _pair_sum(self, labels: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
        """Sum of E_s (times pair_factor) over the edges (p, q) under ``labels`` (N,) int64."""
        return kernels.edge_cost_sum(labels, p, q, self._flat, self.n_sites, self._costs,
                                     self._tau, self.smooth.signed, _ALL)

    def energy_change(self, labels: np.ndarray, new: np.ndarray) -> float:
        """E(new) - E(labels), evaluated on the changed sites and their edges only."""
        labels = np.asarray(labels, dtype=np.int64)
        new = np.asarray(new, dtype=np.int64)
        idx = np.flatnonzero(labels != new)
        delta = self.unary[idx, new[idx]].sum() - self.unary[idx, labels[idx]].sum()
        after, before = kernels.changed_edge_costs(
            labels, new, self.p, self.q, self._flat, self.n_sites, self._costs, self._tau,
            self.smooth.signed)
        delta += after
        delta -= before
        return float(delta)

    def expansion_move(self, labels: np.ndarray, alpha: int, mode: str = "truncate"):
        """The binary problem of expanding ``alpha`` from ``labels`` (§4.4), a BinaryMove:
        x_p = 0 keeps l_p, x_p = 1 switches to alpha (:meth:`fusion_move` with a constant
        proposal; D = V(α, α) = 0)."""
        return self.fusion_move(labels, alpha, mode)

    def active_expansion_move(self, labels: np.ndarray, alpha: int, mode: str = "truncate"):
        """The expansion of ``alpha`` restricted to the sites where it changes something.

        Active sites: label != alpha and alpha allowed (``allowed``, default everywhere). The
        other sites keep their label whatever x is (x_p = 0); an edge from an active site p to
        such a site q (label b) adds V(l_p, b) to u0_p and V(alpha, b) to u1_p exactly, and
        edges between inactive sites are constant. One compiled pass over the edges
        (:func:`~hairgraph.hair.mrf_kernels.expansion_terms`) gathers the terms of the edges
        with an active end, so the move costs O(E) for the pass and O(active sites) for the
        rest. Without ``allowed`` its binary energy is that of :meth:`expansion_move` (same
        truncation of the active-active edges) up to a constant; the edges to sites where α
        is not allowed are exact (never truncated).

        Returns
        -------
        move : BinaryMove on the active sites (``const`` holds the truncated A of its arcs'
            edges only); idx : (M,) int64, the active sites (x_i -> site idx[i]).
        """
        if mode not in ("truncate", "majorize"):
            raise ValueError(f"active_expansion_move: unknown mode '{mode}'")
        labels = np.asarray(labels, dtype=np.int64)
        active = labels != alpha
        if self.allowed is not None:
            active &= self.allowed[:, alpha]
        idx = np.flatnonzero(active)
        sub = np.full(self.n_sites, -1, dtype=np.int64)
        sub[idx] = np.arange(idx.size)
        pu0, pu1, p, q, w, edge, const = kernels.expansion_terms(
            labels, int(alpha), sub, idx.size, self.p, self.q, self._flat, self._costs,
            self._tau, self.smooth.signed, mode == "majorize")
        u0 = self.unary[idx, labels[idx]] + pu0
        u1 = self.unary[idx, alpha] + pu1
        return BinaryMove(u0, u1, p, q, w, float(const), edge), idx

    def swap_move(self, labels: np.ndarray, alpha: int, beta: int) -> tuple:
        """The α-β swap of ``labels`` (Boykov et al. 2001): the sites labelled alpha or beta
        choose between alpha (x = 0) and beta (x = 1); always regular, never truncated.

        Returns
        -------
        move : BinaryMove; base, prop : (N,) int64, the labels of x = 0 and x = 1.
        """
        active = (labels == alpha) | (labels == beta)
        base = np.where(active, alpha, labels)
        prop = np.where(active, beta, labels)
        return self.fusion_move(base, prop), base, prop

    def fusion_move(self, base: np.ndarray, prop, mode: str = "truncate") -> BinaryMove:
        """The binary problem x_p = 0 -> base_p, x_p = 1 -> prop_p (prop an array or one label).

        Per edge: A = V(a, b), B = V(a, d), C = V(c, b), D = V(c, d) with (a, b) the base and
        (c, d) the proposed labels of (p, q), made regular (A + D <= B + C) by ``mode``:
        ``"truncate"`` A <- min(A, B + C - D) (§4.3, a lower bound of the move energy), or
        ``"majorize"`` raise B and C by half the excess A + D - B - C each (an upper bound,
        exact at x = 0: its minimum never raises the energy). Then the decomposition
        A + (C - A) x_p + (D - C) x_q + (B + C - A - D) x_q (1 - x_p): the constant A goes
        to ``const``, (C - A) to u1_p, (D - C) to u1_q, the last term is the arc p -> q.
        """
        n = self.n_sites
        base = np.asarray(base, dtype=np.int64)
        f_base = self.site_vectors(base)
        a, b = base[self.p], base[self.q]
        if np.ndim(prop) == 0:
            c = d = int(prop)
            f_prop = self.fields[c]
            D = np.zeros(self.p.size)
            u1 = self.unary[:, c].copy()
        else:
            prop = np.asarray(prop, dtype=np.int64)
            c, d = prop[self.p], prop[self.q]
            f_prop = self.site_vectors(prop)
            D = self._edge_cost(c, d, f_prop, f_prop)
            u1 = self.unary[np.arange(n), prop]
        A = self._edge_cost(a, b, f_base, f_base)
        B = self._edge_cost(a, d, f_base, f_prop)
        C = self._edge_cost(c, b, f_prop, f_base)
        if mode == "truncate":
            np.minimum(A, B + C - D, out=A)
        elif mode == "majorize":
            half = 0.5 * np.maximum(A + D - B - C, 0.0)
            B += half
            C += half
        else:
            raise ValueError(f"fusion_move: unknown mode '{mode}'")
        u0 = self.unary[np.arange(n), base]
        u1 += np.bincount(self.p, weights=C - A, minlength=n)
        u1 += np.bincount(self.q, weights=D - C, minlength=n)
        w = B + C - A - D
        keep = w > 0
        return BinaryMove(u0, u1, self.p[keep], self.q[keep], w[keep], float(A.sum()))

    @property
    def _flat(self) -> np.ndarray:
        """(K * N, 3) float32 view of ``fields``: row l * N + p is label l's field at p."""
        return self.fields.reshape(-1, 3)

    def site_vectors(self, labels: np.ndarray) -> np.ndarray:
        """(N, 3) float32: each site's field under its label, F_{l_p}(g_p)."""
        n = self.n_sites
        flat = self.fields.reshape(-1, 3)
        return np.take(flat, np.asarray(labels, dtype=np.int64) * n + np.arange(n), axis=0)

    def _edge_cost(self, la, lb, fa: np.ndarray, fb: np.ndarray) -> np.ndarray:
        """E_s of all edges from per-site vectors fa (at p) and fb (at q) and labels."""
        dot = np.einsum("ij,ij->i", np.take(fa, self.p, axis=0), np.take(fb, self.q, axis=0))
        return self._cost_of_dot(dot, la, lb)

    def _cost_of_dot(self, dot: np.ndarray, la, lb) -> np.ndarray:
        if not self.smooth.signed:
            dot = np.abs(dot)
        c0, c1, c2 = (self.smooth.pair_factor * float(c) for c in self.smooth.costs)
        cost = np.where(dot > self.smooth.tau, c1, c2)
        return np.where(np.asarray(la) == np.asarray(lb), c0, cost)


# ---------------------------------------------------------------------------------------------
# Binary moves and max-flow (§4.4)
# ---------------------------------------------------------------------------------------------


@dataclass(eq=False)
class BinaryMove:
    """A submodular binary energy
    ``const + sum_p (u0_p (1 - x_p) + u1_p x_p) + sum_arcs w x_q (1 - x_p)``, w >= 0.

    Attributes
    ----------
    u0, u1 : (N,) float64 unary costs of x = 0 and x = 1.
    p, q : (M,) int64 arc ends; w : (M,) float64 >= 0.
    const : constant term.
    edge : optional (M,) int64, the MRF edge of each arc (what a warm-started cut keys its
        flows on, :class:`ExpansionFlows`).
    """

    u0: np.ndarray
    u1: np.ndarray
    p: np.ndarray
    q: np.ndarray
    w: np.ndarray
    const: float = 0.0
    edge: np.ndarray | None = None

    def energy(self, x: np.ndarray) -> float:
        """The binary energy of x (N,) bool/int."""
        x = np.asarray(x, dtype=bool)
        un = np.where(x, self.u1, self.u0).sum()
        return float(self.const + un + (self.w * (x[self.q] & ~x[self.p])).sum())

    def solve(self, scale: float = 1000.0) -> tuple[np.ndarray, float]:
        """Minimise by one min cut; see :func:`solve_binary`."""
        return solve_binary(self.u0, self.u1, self.p, self.q, self.w, scale)


def solve_binary(
    u0: np.ndarray,
    u1: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    w: np.ndarray,
    scale: float = 1000.0,
) -> tuple[np.ndarray, float]:
    """Minimise ``sum u0 (1 - x) + u1 x + sum w x_q (1 - x_p)`` (w >= 0) by one min cut.

    First the nodes whose unary preference outweighs all their arcs are fixed (x_p = 0 when
    u1_p - u0_p >= the sum of the arc weights at p, x_p = 1 when u0_p - u1_p >= it: an
    optimal choice whatever the neighbours do), their arcs folded into the free ends'
    unaries; the free nodes go to OR-Tools' SimpleMaxFlow (:func:`min_cut`).

    Returns
    -------
    x : (N,) bool, a minimiser (exact up to the integer rounding of the capacities).
    value : the binary energy of x (float, from the unscaled costs).
    """
    u0 = np.asarray(u0, dtype=np.float64)
    u1 = np.asarray(u1, dtype=np.float64)
    p = np.asarray(p, dtype=np.int64)
    q = np.asarray(q, dtype=np.int64)
    w = np.asarray(w, dtype=np.float64)
    n = u0.shape[0]
    total = np.bincount(p, weights=w, minlength=n) + np.bincount(q, weights=w, minlength=n)
    fix1 = u0 - u1 >= total
    fix0 = (u1 - u0 >= total) & ~fix1
    free = ~(fix0 | fix1)
    x = fix1.copy()
    idx = np.flatnonzero(free)
    if idx.size:
        sub = np.full(n, -1, dtype=np.int64)
        sub[idx] = np.arange(idx.size)
        a0, a1 = u0[idx].copy(), u1[idx].copy()
        both = free[p] & free[q]
        to_q = free[q] & fix0[p]  # tail fixed to 0: the arc costs w iff x_q = 1
        from_p = free[p] & fix1[q]  # head fixed to 1: the arc costs w iff x_p = 0
        a1 += np.bincount(sub[q[to_q]], weights=w[to_q], minlength=idx.size)
        a0 += np.bincount(sub[p[from_p]], weights=w[from_p], minlength=idx.size)
        x[idx] = min_cut(a0, a1, sub[p[both]], sub[q[both]], w[both], scale)
    value = np.where(x, u1, u0).sum() + (w * (x[q] & ~x[p])).sum()
    return x, float(value)


def min_cut(
    u0: np.ndarray,
    u1: np.ndarray,
    p: np.ndarray,
    q: np.ndarray,
    w: np.ndarray,
    scale: float = 1000.0,
) -> np.ndarray:
    """The min-cut minimiser x (N,) bool of the binary energy of :func:`solve_binary`.

    Capacities are the costs times ``scale`` rounded to int64. Terminals s = N and t = N + 1:
    arcs s -> p with Q (u1_p - m_p), p -> t with Q (u0_p - m_p) (m = min(u0, u1)) and p -> q
    with Q w, added in bulk; x_p = 1 iff p is not on the source side of the min cut.
    """
    n = u0.shape[0]
    m = np.minimum(u0, u1)
    nodes = np.arange(n, dtype=np.int64)
    s, t = n, n + 1
    tails = np.concatenate([np.full(n, s), nodes, p, [s]])
    heads = np.concatenate([nodes, np.full(n, t), q, [t]])
    caps = np.rint(np.concatenate([u1 - m, u0 - m, w, [0.0]]) * scale).astype(np.int64)
    keep = caps > 0
    keep[-1] = True  # a zero arc s -> t keeps both terminals in the graph
    flow = max_flow.SimpleMaxFlow()
    flow.add_arcs_with_capacity(tails[keep], heads[keep], caps[keep])
    status = flow.solve(s, t)
    if status != flow.OPTIMAL:
        raise RuntimeError(f"min_cut: max-flow failed with status {status}")
    source = np.asarray(flow.get_source_side_min_cut(), dtype=np.int64)
    x = np.ones(n, dtype=bool)
    x[source[source < n]] = False
    return x


@dataclass(eq=False)
class _Flow:
    """A feasible flow of one move graph (int64, capacity units), keyed by MRF site and edge:
    ``source`` and ``sink`` on the t-links of the sites ``sites`` (sorted), ``arc`` on the
    arcs of the edges ``edges`` (sorted)."""

    sites: np.ndarray
    source: np.ndarray
    sink: np.ndarray
    edges: np.ndarray
    arc: np.ndarray


class ExpansionFlows:
    """Warm-started min cuts of the expansion moves (dynamic graph cuts, Kohli & Torr 2005).

    The max flow of a label's last move is kept, by site and edge. The next move of that
    label (other moves changed the labelling meanwhile) starts from it: each arc keeps
    min(old flow, new capacity); where that breaks conservation at a node, the excess goes
    to the sink (the deficit comes from the source), raising both t-links of the node by the
    same amount where they lack room, which adds a constant to every cut. OR-Tools then
    solves the residual graph, which only carries the flow the changes made possible. The
    cut is the one of a fresh solve: its source side, the nodes reachable from s in the final
    residual graph (found from the arcs' flows, as OR-Tools' get_source_side_min_cut does),
    is the same for every maximum flow (the minimal minimum cut), and the residual graph of
    (warm flow + residual max flow) is that of a maximum flow of the move graph. On the
    demo's 2 mm band the second cycle's max flows take about 60 % of fresh solves' time.
    """

    def __init__(self) -> None:
        self._flows: dict = {}

    def min_cut(self, key, move: BinaryMove, idx: np.ndarray, scale: float) -> np.ndarray:
        """x (M,) bool minimising ``move`` (on the sites ``idx``, sorted; arcs on the sorted
        edges ``move.edge``), warm-started from the flow stored under ``key``, which it then
        replaces."""
        m = idx.size
        low = np.minimum(move.u0, move.u1)
        cs = np.rint((move.u1 - low) * scale).astype(np.int64)
        ct = np.rint((move.u0 - low) * scale).astype(np.int64)
        cw = np.rint(move.w * scale).astype(np.int64)
        fs, ft, fa = self._start(self._flows.get(key), idx, move, cs, ct, cw)
        tails, heads, caps, slot = kernels.residual_arcs(cs, ct, cw, fs, ft, fa, move.p, move.q)
        flow = max_flow.SimpleMaxFlow()
        flow.add_arcs_with_capacity(tails, heads, caps)
        status = flow.solve(m, m + 1)
        if status != flow.OPTIMAL:
            raise RuntimeError(f"min_cut: max-flow failed with status {status}")
        added = np.asarray(flow.flows(np.arange(tails.size)), dtype=np.int64)
        # OR-Tools' get_source_side_min_cut, without its list of Python ints
        x = ~kernels.source_side(tails, heads, caps, added, m + 2, m)[:m]
        kernels.add_flows(added, slot, fs, ft, fa)
        self._flows[key] = _Flow(idx, fs, ft, move.edge, fa)
        return x

    @staticmethod
    def _start(old: _Flow | None, idx, move, cs, ct, cw):
        """The warm flow (source, sink, arc) on the new graph; cs and ct are raised in place
        where a node's t-links lack room for its imbalance."""
        if old is None:
            return np.zeros_like(cs), np.zeros_like(ct), np.zeros_like(cw)
        fs = np.minimum(kernels.sorted_lookup(old.sites, old.source, idx), cs)
        ft = np.minimum(kernels.sorted_lookup(old.sites, old.sink, idx), ct)
        fa = np.minimum(kernels.sorted_lookup(old.edges, old.arc, move.edge), cw)
        net = kernels.net_inflow(fs, ft, move.p, move.q, fa)
        excess, deficit = np.maximum(net, 0), np.maximum(-net, 0)
        raise_by = np.maximum(excess - (ct - ft), 0) + np.maximum(deficit - (cs - fs), 0)
        cs += raise_by
        ct += raise_by
        return fs + deficit, ft + excess, fa


# ---------------------------------------------------------------------------------------------
# α-expansion (§4.3-§4.5)
# ---------------------------------------------------------------------------------------------


class Seconds(dict):
    """Wall seconds per phase, accumulated over calls: ``with seconds("maxflow"): ...``."""

    @contextlib.contextmanager
    def __call__(self, phase: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self[phase] = self.get(phase, 0.0) + time.perf_counter() - start


@dataclass
class ExpansionReport:
    """What :func:`alpha_expansion` did.

    initial_energy : Eq. 3 of the starting labelling.
    cycle_energies : Eq. 3 after each cycle (exact, recomputed).
    move_energies : energy after each move (attempted moves included; never increasing).
    moves_accepted, moves_tried : counts.
    seconds : wall time.
    phases : wall seconds per phase, summed over the moves: ``move`` (building the move
        graphs), ``maxflow`` (:func:`solve_binary`), ``accept`` (the energy change of the
        moved labelling), ``energy`` (the full Eq. 3 at the start and after each cycle),
        ``prune`` (the dominated labels, once).
    """

    initial_energy: float = 0.0
    cycle_energies: list[float] = field(default_factory=list)
    move_energies: list[float] = field(default_factory=list)
    moves_accepted: int = 0
    moves_tried: int = 0
    seconds: float = 0.0
    phases: Seconds = field(default_factory=Seconds)

    @property
    def cycles(self) -> int:
        return len(self.cycle_energies)

    @property
    def energy(self) -> float:
        return self.cycle_energies[-1] if self.cycle_energies else self.initial_energy


def voronoi_labels(unary: np.ndarray) -> np.ndarray:
    """The initial labelling argmin_k E_d (§4.5 step 1), (N,) int64."""
    return np.argmin(unary, axis=1).astype(np.int64)


def _accept(problem: MRFProblem, labels, new, energy):
    """(new, energy) if the labelling ``new`` has a lower Eq. 3 energy, else None."""
    if np.array_equal(new, labels):
        return None
    delta = problem.energy_change(labels, new)
    if delta < -1e-9 * max(1.0, abs(energy)):
        return new, energy + delta
    return None


def _try_expansion(problem: MRFProblem, labels, alpha, energy, scale, mode, clock: Seconds,
                   flows: ExpansionFlows):
    """One expansion of ``alpha``: the new (labels, energy) if it lowers the energy."""
    with clock("move"):
        move, idx = problem.active_expansion_move(labels, alpha, mode)
    if idx.size == 0:
        return None
    with clock("maxflow"):
        x = flows.min_cut((alpha, mode), move, idx, scale)
    if not x.any():
        return None
    with clock("accept"):
        new = labels.copy()
        new[idx[x]] = alpha
        return _accept(problem, labels, new, energy)


def _try_swap(problem: MRFProblem, labels, alpha, beta, energy, scale, clock: Seconds):
    """One α-β swap: the new (labels, energy) if it lowers the energy."""
    if not ((labels == alpha).any() or (labels == beta).any()):
        return None
    with clock("move"):
        move, base, prop = problem.swap_move(labels, alpha, beta)
    with clock("maxflow"):
        x, _ = move.solve(scale)
    with clock("accept"):
        return _accept(problem, labels, np.where(x, prop, base), energy)


def _moves(n_labels: int, fallback: bool, swaps: bool):
    """The moves of one cycle: ("expand", α, mode) and ("swap", α, β)."""
    for alpha in range(n_labels):
        yield ("expand", alpha, "truncate")
        if fallback:
            yield ("expand", alpha, "majorize")
    if swaps:
        for alpha in range(n_labels):
            for beta in range(alpha + 1, n_labels):
                yield ("swap", alpha, beta)


def _cycle(problem, labels, energy, scale, fallback, swaps, report, tried, flows):
    """One cycle of moves; returns (labels, energy, accepted). ``tried`` maps a move to the
    count of accepted moves when it was last tried: a move tried on the same labelling is
    skipped (it would give the same result)."""
    accepted = 0
    skip = -1
    for move in _moves(problem.n_labels, fallback, swaps):
        kind, alpha, extra = move
        if kind == "expand" and extra == "majorize" and skip == alpha:
            continue  # the truncated move of this label was accepted
        if tried.get(move) == report.moves_accepted + accepted:
            continue  # nothing changed since this move was last tried
        tried[move] = report.moves_accepted + accepted
        if kind == "expand":
            result = _try_expansion(problem, labels, alpha, energy, scale, extra, report.phases,
                                    flows)
        else:
            result = _try_swap(problem, labels, alpha, extra, energy, scale, report.phases)
        report.moves_tried += 1
        if result is not None:
            labels, energy = result
            accepted += 1
            skip = alpha if kind == "expand" else -1
        report.move_energies.append(energy)
    return labels, energy, accepted


def alpha_expansion(
    problem: MRFProblem,
    labels: np.ndarray | None = None,
    max_cycles: int = 20,
    scale: float = 1000.0,
    fallback: bool = False,
    swaps: bool = False,
    tol: float = 0.0,
    prune: bool = True,
) -> tuple[np.ndarray, ExpansionReport]:
    """Minimise Eq. 3 by α-expansion with truncated moves and the accept-if-lower rule.

    Parameters
    ----------
    problem : the MRF.
    labels : (N,) int initial labelling; default the Voronoi labelling argmin_k E_d.
    max_cycles : cap on the cycles (a cycle expands every label once); iteration stops
        earlier after a cycle without an accepted move. A move is skipped when no move was
        accepted since it was last tried (its result would be the same).
    scale : Q, the integer scale of the max-flow capacities.
    fallback : when the truncated move of a label is rejected, try the majorised move of
        the same label (``expansion_move(mode="majorize")``) before going on; it reaches
        minima the truncated moves alone miss (rarely: none seen on 12-site instances).
    swaps : after the expansions of a cycle, also run the K (K - 1) / 2 α-β swaps (always
        regular, exact moves). Expansion is a local method: on 12-site, 3-label instances with
        uniform random data costs in [0, 60] it reaches the brute-force optimum on 194 of 200
        seeds, stuck in the other six at a one-label state from which only a two-label move
        helps (swaps do not rescue those either).
    tol : also stop after a cycle that lowered the energy by at most ``tol * |E|`` (0: run
        to convergence).
    prune : never expand a label where it is dominated (:meth:`MRFProblem.undominated`: no
        minimiser of Eq. 3 has it there), which keeps every move's graph to the sites where
        its label may win. The minimisers are those of the unpruned problem; the moves'
        path can differ (α-expansion is local); on the editor's 12-stroke preview and the
        demo's Combine (its coarse solve) the labels come out the same, and the max flows
        take 0.23 instead of 0.70 s (preview, 35,721 sites, 13 labels) and 0.12 instead of
        0.20 s (demo).

    Returns
    -------
    labels : (N,) int64.
    report : ExpansionReport.
    """
    t0 = time.perf_counter()
    labels = voronoi_labels(problem.unary) if labels is None else np.array(labels, np.int64)
    report = ExpansionReport()
    if prune and problem.n_sites:
        with report.phases("prune"):
            problem = problem.without_dominated()
    with report.phases("energy"):
        energy = report.initial_energy = problem.energy(labels)
    tried: dict = {}
    flows = ExpansionFlows()
    for _ in range(max_cycles if problem.n_sites else 0):
        before = energy
        labels, energy, accepted = _cycle(
            problem, labels, energy, scale, fallback, swaps, report, tried, flows
        )
        with report.phases("energy"):
            energy = problem.energy(labels)
        report.cycle_energies.append(energy)
        report.moves_accepted += accepted
        if accepted == 0 or before - energy <= tol * abs(energy):
            break
    report.seconds = time.perf_counter() - t0
    return labels, report
