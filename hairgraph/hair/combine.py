"""Hairstyle combination on voxel fields (ALGORITHMS.md §4.5, §4.6): the MRF of
:mod:`hairgraph.hair.mrf` solved coarse-to-fine, and the combined field and hair volume.

Schedule (§4.5): the sites of the fine (2 mm) grid are grouped into ``factor**3`` blocks;
the blocks holding a fine site are the coarse (8 mm) sites, with each label's field
block-averaged and renormalised and E_d computed at the block centres. The coarse MRF is
solved from the Voronoi labelling; its labels are copied to the fine sites of each block
(nearest-neighbour upsampling); the fine sites whose block lies within ``band_coarse_vox``
coarse voxels of a coarse label boundary form the band, which is re-solved with its
neighbours outside the band fixed: each edge from a band site p to a fixed site q labelled b
adds V_pq(l, b) to p's unary cost of every label l.

Grid scaling (§4.2): with ``grid_scale=True`` E_d is multiplied by h / ``reference_mm`` (4 at
8 mm for a 2 mm reference), so that the coarse solve weighs data against smoothness as the
fine one does.

Outputs (§4.6): label volume L (int8, int16 beyond 127 labels; -1 outside the sites),
F_c(g) = F_{L(g)}(g) and occ_c(g) = occ_{E_{L(g)}}(g) (False outside the sites).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from hairgraph.hair import mrf_kernels as kernels
from hairgraph.hair.field_kernels import block_sums
from hairgraph.hair.grid import Grid, block_any
from hairgraph.hair.mrf import (
    MRFProblem,
    Seconds,
    SiteGraph,
    Smoothness,
    alpha_expansion,
    build_sites,
    data_costs,
    strand_distance,
)

__all__ = [
    "CombineResult",
    "combine_fields",
    "combined_outputs",
    "fine_energy",
    "label_volume",
]


@dataclass(eq=False)
class CombineResult:
    """The combined hairstyle volume.

    Attributes
    ----------
    labels : (Nx, Ny, Nz) int8 (int16 for > 127 labels), the label per site, -1 elsewhere.
    direction : (Nx, Ny, Nz, 3) float32, F_c; zeros outside the sites.
    occupancy : (Nx, Ny, Nz) bool, occ_c.
    report : dict of sizes, energies, cycles and seconds (see :func:`combine_fields`).
    """

    labels: np.ndarray
    direction: np.ndarray
    occupancy: np.ndarray
    report: dict = field(default_factory=dict)


def label_volume(sites: SiteGraph, labels: np.ndarray, n_labels: int) -> np.ndarray:
    """(Nx, Ny, Nz) label volume, -1 outside the sites; int8 up to 127 labels, else int16."""
    dtype = np.int8 if n_labels <= 127 else np.int16
    vol = np.full(sites.site_id.shape, -1, dtype=dtype)
    vol.reshape(-1)[sites.flat] = labels
    return vol


def _flat_view(volume) -> np.ndarray:
    """A (Nx, Ny, Nz[, C]) volume as (Nx * Ny * Nz[, C]) (a view when contiguous)."""
    volume = np.asarray(volume)
    return volume.reshape((-1,) + volume.shape[3:])


def _present(labels: np.ndarray) -> np.ndarray:
    """The distinct values of a non-negative int array, ascending (np.unique by counting)."""
    return np.flatnonzero(np.bincount(labels)) if labels.size else labels[:0]


def _gather_labelled(volumes, labels: np.ndarray, flat: np.ndarray, out: np.ndarray):
    """out[s] = volumes[labels[s]] at the flat voxel index flat[s], for every s (one gather
    per label)."""
    for lab in _present(labels):
        m = labels == lab
        out[m] = np.take(_flat_view(volumes[int(lab)]), flat[m], axis=0)
    return out


def combined_outputs(labels: np.ndarray, directions, occupancies) -> tuple[np.ndarray, np.ndarray]:
    """F_c = F_{L(g)}(g) and occ_c = occ_{E_{L(g)}}(g) (§4.6).

    Parameters
    ----------
    labels : (Nx, Ny, Nz) int label volume, -1 outside the sites.
    directions : K arrays (Nx, Ny, Nz, 3) (or one (K, Nx, Ny, Nz, 3) array).
    occupancies : K arrays (Nx, Ny, Nz) bool (or one (K, Nx, Ny, Nz) array).

    Returns
    -------
    direction : (Nx, Ny, Nz, 3) float32, zeros outside the sites.
    occupancy : (Nx, Ny, Nz) bool, False outside the sites.
    """
    labels = np.asarray(labels)
    flat = np.flatnonzero(labels.reshape(-1) >= 0)
    lab = labels.reshape(-1)[flat].astype(np.int64)
    direction = np.zeros(labels.shape + (3,), dtype=np.float32)
    occupancy = np.zeros(labels.shape, dtype=bool)
    direction.reshape(-1, 3)[flat] = _gather_labelled(
        directions, lab, flat, np.empty((lab.size, 3), dtype=np.float32)
    )
    occupancy.reshape(-1)[flat] = _gather_labelled(
        occupancies, lab, flat, np.empty(lab.size, bool)
    )
    return direction, occupancy


def _eq5(smooth: Smoothness, dtype) -> tuple[np.ndarray, np.floating]:
    """Eq. 5 costs (pair factor applied) and tau in the fields' ``dtype`` (the dot and its
    comparison with tau run in that precision, as numpy's with a Python float tau)."""
    costs = np.array([smooth.pair_factor * float(c) for c in smooth.costs])
    return costs, np.dtype(dtype).type(smooth.tau)


def fine_energy(
    sites: SiteGraph,
    labels: np.ndarray,
    directions,
    strand_samples,
    grid: Grid,
    smooth: Smoothness,
    d_max: float | None = None,
    e_scale: float = 1.0,
    mask: np.ndarray | None = None,
) -> float:
    """Eq. 3 of a labelling of ``sites`` without building the (N, K) problem: E_d only for
    each site's own label (one distance per site), E_s from the volumes directly.
    With ``mask`` (N,) bool: only the masked sites and the edges between two of them."""
    labels = np.asarray(labels, dtype=np.int64)
    counted = np.ones(labels.size, dtype=bool) if mask is None else np.asarray(mask, bool)
    idx = np.flatnonzero(counted)
    own = labels[idx]
    data = 0.0
    for lab in _present(own):
        centres = grid.index_to_world(sites.site_ijk[idx[own == lab]])
        d = strand_distance(strand_samples[int(lab)], centres, d_max)
        data += float(d.sum()) * e_scale
    f = np.zeros((labels.size, 3))  # the own-label vectors of the counted sites
    f[idx] = _gather_labelled(directions, own, sites.flat[idx], np.empty((idx.size, 3)))
    costs, tau = _eq5(smooth, f.dtype)
    p, q = sites.edges[:, 0], sites.edges[:, 1]
    return data + kernels.edge_cost_sum(labels, p, q, f, 0, costs, tau, smooth.signed,
                                        counted)


def _site_fields(directions, flat: np.ndarray) -> np.ndarray:
    """(K, N, 3) float32: every label's field at the sites of flat voxel indices ``flat``
    (one gather per distinct direction array)."""
    out = np.empty((len(directions), flat.size, 3), dtype=np.float32)
    done: dict[int, int] = {}
    for k, vol in enumerate(directions):
        if id(vol) in done:
            out[k] = out[done[id(vol)]]
        else:
            out[k] = np.take(_flat_view(vol), flat, axis=0)
            done[id(vol)] = k
    return out


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def _block_fields(directions, blocks: np.ndarray, factor: int) -> np.ndarray:
    """(K, M, 3) float32: each label's field summed over the ``factor**3`` blocks ``blocks``
    (M, 3) (voxels past the high end count as zero, as in ``block_sum``) and renormalised;
    one compiled pass over the listed blocks per distinct direction array."""
    out, done = [], {}
    blocks = np.ascontiguousarray(blocks, dtype=np.int64)
    for vol in directions:
        if id(vol) not in done:
            vol32 = np.ascontiguousarray(vol, dtype=np.float32)
            done[id(vol)] = _normalize(block_sums(vol32, blocks, factor))
        out.append(done[id(vol)])
    return np.stack(out)


@dataclass(eq=False)
class _Level:
    """The coarse solve as the band sees it: the coarse sites, their labels, the block
    factor and each fine site's coarse site (its block)."""

    sites: SiteGraph
    labels: np.ndarray
    factor: int
    parent: np.ndarray

    def near(self, region: np.ndarray, width: float) -> np.ndarray:
        """(N_coarse,) bool: coarse sites within ``width`` coarse voxels of the coarse sites
        ``region`` (N_coarse,) bool (Euclidean distance between voxel centres)."""
        vol = np.zeros(self.sites.site_id.shape, dtype=bool)
        vol.reshape(-1)[self.sites.flat[region]] = True
        if not vol.any():
            return np.zeros(self.sites.n_sites, dtype=bool)
        near = ndimage.distance_transform_edt(~vol) <= width
        return near.reshape(-1)[self.sites.flat]


def _coarse_problem(sites, directions, strand_samples, grid, factor, smooth, d_max, escale):
    """The coarse sites (blocks holding a fine site) and their MRF."""
    coarse_grid = grid.downsample(factor)
    coarse = SiteGraph.from_mask(block_any(sites.site_id >= 0, factor))
    fields = _block_fields(directions, coarse.site_ijk, factor)
    centres = coarse_grid.index_to_world(coarse.site_ijk)
    unary = data_costs(strand_samples, centres, d_max, escale(coarse_grid.spacing))
    return coarse, MRFProblem(unary, fields, coarse.edges, smooth)


def _band(level: _Level, width: float) -> np.ndarray:
    """(N_fine,) bool: fine sites whose block is within ``width`` coarse voxels of a coarse
    label boundary (a coarse site with a 6-neighbour of another label)."""
    p, q = level.sites.edges[:, 0], level.sites.edges[:, 1]
    cut = level.labels[p] != level.labels[q]
    boundary = np.zeros(level.sites.n_sites, dtype=bool)
    boundary[p[cut]] = boundary[q[cut]] = True
    return level.near(boundary, width)[level.parent]


def _fold_fixed(unary, band_fields, row, fixed, labels, directions, sites, sm) -> None:
    """Add V_pq(l, b) of every edge from a band site p (its band row ``row``) to a fixed site
    q (``fixed``, label b) to p's unary cost of each label l."""
    if row.size == 0:
        return
    bl = labels[fixed]
    f_fixed = _gather_labelled(directions, bl, sites.flat[fixed], np.empty((bl.size, 3)))
    c0, c1, c2 = (sm.pair_factor * float(c) for c in sm.costs)
    n = unary.shape[0]
    for lab in range(unary.shape[1]):
        dot = np.einsum("ij,ij->i", band_fields[lab][row], f_fixed)
        if not sm.signed:
            dot = np.abs(dot)
        cost = np.where(bl == lab, c0, np.where(dot > sm.tau, c1, c2))
        unary[:, lab] += np.bincount(row, weights=cost, minlength=n)


FORBIDDEN = 1e15  # unary cost of a label out of a band site's reach (never chosen)


def _allowed_labels(band: np.ndarray, level: _Level, n_labels: int, width: float):
    """(N_band, K) bool for the fine sites ``band`` (indices): label l is allowed where the
    site's block lies within ``width`` coarse voxels of the coarse region of l (the coarse
    solve ruled out the others; the α-expansions of the band then only touch the sites near
    α's region, and the max-flow graphs stay small). Forbidden labels get the unary cost
    FORBIDDEN."""
    parent = level.parent[band]
    allowed = np.zeros((band.size, n_labels), dtype=bool)
    for lab in range(n_labels):
        allowed[:, lab] = level.near(level.labels == lab, width)[parent]
    return allowed


def _band_problem(sites, band, labels, directions, strands, grid, sm, d_max, es, allowed):
    """The MRF of the band sites ``band`` (indices) with the fixed neighbours folded in.
    ``allowed`` is the (N_band, K) mask of allowed labels, or None (all)."""
    band_index = np.full(sites.n_sites, -1, dtype=np.int64)
    band_index[band] = np.arange(band.size)
    bp, bq, row, fixed = kernels.split_edges(band_index, sites.edges[:, 0], sites.edges[:, 1])
    fields = _site_fields(directions, sites.flat[band])
    centres = grid.index_to_world(sites.site_ijk[band])
    unary = data_costs(strands, centres, d_max, es(grid.spacing), mask=allowed, fill=FORBIDDEN)
    _fold_fixed(unary, fields, row, fixed, labels, directions, sites, sm)
    return MRFProblem(unary, fields, np.stack([bp, bq], axis=1), sm, allowed=allowed)


def combine_fields(
    directions,
    occupancies,
    strand_samples,
    grid: Grid,
    head_inside: np.ndarray | None = None,
    smooth: Smoothness | None = None,
    factor: int = 4,
    band_coarse_vox: float = 1.5,
    dilate_vox: float = 2.0,
    d_max: float | None = 300.0,
    grid_scale: bool = True,
    reference_mm: float = 2.0,
    max_cycles: int = 20,
    tol: float = 1e-4,
    report_energy: bool = True,
    restrict_labels: bool = True,
    label_reach: float | None = None,
) -> CombineResult:
    """Combine K labelled fields by the coarse-to-fine MRF (§4.5) into F_c, occ_c (§4.6).

    Parameters
    ----------
    directions : K arrays (Nx, Ny, Nz, 3) float, the labels' fields F_k on ``grid``.
    occupancies : K arrays (Nx, Ny, Nz) bool, occ_k.
    strand_samples : K arrays (n, 3) float, mm; each label's best-matching strand S_k (or a
        float: a label without a strand whose E_d is that constant, mm).
    grid : the fine grid (2 mm).
    head_inside : (Nx, Ny, Nz) bool or None; removed from the sites.
    smooth : Eq. 5 parameters (default ``Smoothness()``).
    factor : coarse block size in fine voxels (4: 2 mm -> 8 mm); 1 solves the fine grid
        directly.
    band_coarse_vox : half-width of the band around coarse label boundaries, coarse voxels.
        On the demo (5 labels, 2.1M sites) 1.5 keeps 97.5 % of the energy decrease of 3.0
        (the final energy is 7e-5 higher) with 72 % of its band sites and 40 % of its time.
    dilate_vox : site dilation of the occupancies, fine voxels.
    d_max : cap of E_d, mm (None: no cap).
    grid_scale, reference_mm : multiply E_d by h / reference_mm at each level.
    max_cycles : α-expansion cycle cap per level.
    tol : per level, stop after a cycle that lowered the energy by at most ``tol * |E|``
        (0: to convergence). On the demo's 2 mm band the second cycle gains 9e-6 of the
        energy and the later ones nothing.
    report_energy : evaluate the Eq. 3 energy of the fine labelling before and after the
        band solve (one distance per site off the band).
    restrict_labels : in the band solve, allow a label only at the sites within
        ``band_coarse_vox`` coarse voxels of its coarse region (the labels farther away
        were ruled out by the coarse solve); keeps every band α-expansion local.
    label_reach : with ``restrict_labels``, the distance in coarse voxels from a label's
        coarse region within which it is allowed (default ``band_coarse_vox``).

    Returns
    -------
    CombineResult; ``report`` holds ``sites``, ``edges`` (fine), ``coarse_sites``,
    ``coarse_edges``, ``band_sites``, ``band_edges``, ``coarse`` and ``band``
    (ExpansionReport, with seconds per move phase), ``energy_upsampled`` and ``energy``
    (fine Eq. 3, if requested) and ``seconds`` per stage: ``sites``, ``coarse_problem``
    (block fields, E_d), ``coarse_solve``, ``band_select`` (band and allowed labels),
    ``band_problem`` (fields, E_d, folded edges), ``band_solve``, ``energy``, ``outputs``
    and ``total``.
    """
    sm = Smoothness() if smooth is None else smooth

    def es(h):
        return h / reference_mm if grid_scale else 1.0

    clock = Seconds()
    start = time.perf_counter()
    solve = {"max_cycles": max_cycles, "tol": tol}
    with clock("sites"):
        sites = build_sites(np.asarray(occupancies, dtype=bool), head_inside, dilate_vox)
    rep: dict = {"sites": sites.n_sites, "edges": int(sites.edges.shape[0])}
    level = _solve_coarse(sites, directions, strand_samples, grid, factor, sm, d_max, es,
                          solve, rep, clock)
    labels = np.zeros(0, dtype=np.int64) if level is None else level.labels[level.parent]
    band = None
    if level is not None and level.factor > 1:
        reach = band_coarse_vox if label_reach is None else label_reach
        band, labels = _solve_band(sites, labels, level, (band_coarse_vox, reach), directions,
                                   strand_samples, grid, sm, d_max, es, solve, rep,
                                   restrict_labels, clock)
    else:
        rep.update(band_sites=0, band_edges=0, band=None)
    if report_energy:
        with clock("energy"):
            ekw = dict(smooth=sm, d_max=d_max, e_scale=es(grid.spacing))
            _report_energy(rep, sites, band, labels, directions, strand_samples, grid, ekw)
    with clock("outputs"):
        vol = label_volume(sites, labels, len(strand_samples))
        direction, occ = combined_outputs(vol, directions, occupancies)
    rep["seconds"] = dict(clock)
    rep["seconds"]["total"] = time.perf_counter() - start
    return CombineResult(vol, direction, occ, rep)


def _report_energy(rep, sites, band, labels, directions, strands, grid, ekw) -> None:
    """rep["energy_upsampled"], rep["energy"]: the fine Eq. 3 before and after the band
    solve. With a band (its site indices): the energy of the sites off the band and their
    edges (constant) plus the band problem's initial and final energies (whose unaries hold
    the edges across)."""
    report = rep.get("band")
    if report is None or band is None:
        rep["energy_upsampled"] = rep["energy"] = fine_energy(
            sites, labels, directions, strands, grid, **ekw
        )
        return
    off = np.ones(sites.n_sites, dtype=bool)
    off[band] = False
    off_energy = fine_energy(sites, labels, directions, strands, grid, **ekw, mask=off)
    rep["energy_upsampled"] = off_energy + report.initial_energy
    rep["energy"] = off_energy + report.energy


def _solve_coarse(sites, directions, strands, grid, factor, sm, d_max, es, solve, rep, clock):
    """The coarse solve, a _Level (None without sites); fills ``rep``."""
    if sites.n_sites == 0:
        rep.update(coarse_sites=0, coarse_edges=0, coarse=None)
        return None
    with clock("coarse_problem"):
        coarse, problem = _coarse_problem(sites, directions, strands, grid, factor, sm, d_max,
                                          es)
        parent = coarse.site_id.reshape(-1)[
            np.ravel_multi_index(tuple((sites.site_ijk // factor).T), coarse.site_id.shape)
        ].astype(np.int64)
    with clock("coarse_solve"):
        coarse_labels, report = alpha_expansion(problem, **solve)
    rep.update(coarse_sites=coarse.n_sites, coarse_edges=int(coarse.edges.shape[0]))
    rep["coarse"] = report
    return _Level(coarse, coarse_labels, factor, parent)


def _solve_band(sites, labels, level, widths, directions, strands, grid, sm, d_max, es, solve,
                rep, restrict, clock):
    """Band re-solve at the fine level: (band site indices or None, final (N_fine,) labels);
    fills ``rep``."""
    width, reach = widths
    with clock("band_select"):
        band = np.flatnonzero(_band(level, width))
        allowed = _allowed_labels(band, level, len(strands), reach) if restrict else None
    rep["band_sites"] = int(band.size)
    if band.size == 0:
        rep.update(band_edges=0, band=None)
        return None, labels
    with clock("band_problem"):
        problem = _band_problem(sites, band, labels, directions, strands, grid, sm, d_max, es,
                                allowed)
    rep["band_edges"] = int(problem.edges.shape[0])
    with clock("band_solve"):
        # the allowed labels already keep the band's moves local: pruning the dominated ones
        # there (0.06 s on the demo) leaves its max flows as they were
        band_labels, report = alpha_expansion(problem, labels[band], prune=False, **solve)
    rep["band"] = report
    labels = labels.copy()
    labels[band] = band_labels
    return band, labels
