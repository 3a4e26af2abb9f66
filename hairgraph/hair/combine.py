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
from scipy.spatial import cKDTree

from hairgraph.hair.grid import Grid, block_any
from hairgraph.hair.mrf import (
    MRFProblem,
    SiteGraph,
    Smoothness,
    alpha_expansion,
    build_sites,
    data_costs,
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
    i, j, k = sites.site_ijk.T
    vol[i, j, k] = labels
    return vol


def _gather_labelled(volumes, labels: np.ndarray, ijk: np.ndarray, out: np.ndarray):
    """out[s] = volumes[labels[s]][ijk[s]] for every s (one gather per label)."""
    for lab in np.unique(labels):
        m = labels == lab
        i, j, k = ijk[m].T
        out[m] = volumes[int(lab)][i, j, k]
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
    ijk = np.argwhere(labels >= 0)
    lab = labels[tuple(ijk.T)].astype(np.int64)
    direction = np.zeros(labels.shape + (3,), dtype=np.float32)
    occupancy = np.zeros(labels.shape, dtype=bool)
    direction[tuple(ijk.T)] = _gather_labelled(directions, lab, ijk, np.empty((lab.size, 3)))
    occupancy[tuple(ijk.T)] = _gather_labelled(occupancies, lab, ijk, np.empty(lab.size, bool))
    return direction, occupancy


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
    each site's own label (one KD-tree query per site), E_s from the volumes directly.
    With ``mask`` (N,) bool: only the masked sites and the edges between two of them."""
    centres = grid.index_to_world(sites.site_ijk)
    labels = np.asarray(labels, dtype=np.int64)
    p, q = sites.edges[:, 0], sites.edges[:, 1]
    if mask is not None:
        both = mask[p] & mask[q]
        p, q = p[both], q[both]
    bound = np.inf if d_max is None else float(d_max)
    data = 0.0
    for lab in np.unique(labels):
        m = labels == lab
        if mask is not None:
            m &= mask
        pts = np.asarray(strand_samples[int(lab)], dtype=np.float64).reshape(-1, 3)
        d, _ = cKDTree(pts).query(centres[m], distance_upper_bound=bound, workers=2)
        data += float(np.minimum(d, bound).sum()) * e_scale
    f = _gather_labelled(directions, labels, sites.site_ijk, np.empty((labels.size, 3)))
    dot = np.einsum("ij,ij->i", f[p], f[q])
    if not smooth.signed:
        dot = np.abs(dot)
    c0, c1, c2 = (smooth.pair_factor * float(c) for c in smooth.costs)
    cost = np.where(labels[p] == labels[q], c0, np.where(dot > smooth.tau, c1, c2))
    return data + float(cost.sum())


def _site_fields(directions, ijk: np.ndarray) -> np.ndarray:
    """(K, N, 3) float32: every label's field at the sites ``ijk (N, 3)``."""
    i, j, k = ijk.T
    return np.stack([np.asarray(d[i, j, k], dtype=np.float32) for d in directions])


def _normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def _block_fields(directions, blocks: np.ndarray, factor: int) -> np.ndarray:
    """(K, M, 3) float32: each label's field summed over the ``factor**3`` blocks ``blocks``
    (M, 3) (voxels past the high end count as zero, as in ``block_sum``) and renormalised;
    gathered at the listed blocks only, once per distinct direction array."""
    d = np.arange(factor)
    offs = np.stack(np.meshgrid(d, d, d, indexing="ij"), axis=-1).reshape(-1, 3)
    out, done, flat = [], {}, None
    for vol in directions:
        if id(vol) not in done:
            if flat is None:
                shape = np.asarray(vol.shape[:3])
                ijk = blocks[:, None, :] * factor + offs[None]  # (M, f^3, 3)
                ok = (ijk < shape).all(axis=2)
                flat = np.ravel_multi_index(tuple(np.minimum(ijk, shape - 1).T), vol.shape[:3])
                flat = flat.T
            vecs = np.take(np.asarray(vol, dtype=np.float32).reshape(-1, 3), flat, axis=0)
            vecs[~ok] = 0.0
            done[id(vol)] = _normalize(vecs.sum(axis=1))
        out.append(done[id(vol)])
    return np.stack(out)


def _coarse_problem(sites, directions, strand_samples, grid, factor, smooth, d_max, escale):
    """The coarse sites (blocks holding a fine site) and their MRF."""
    coarse_grid = grid.downsample(factor)
    mask = np.zeros(sites.site_id.shape, dtype=bool)
    mask[tuple(sites.site_ijk.T)] = True
    coarse = SiteGraph.from_mask(block_any(mask, factor))
    fields = _block_fields(directions, coarse.site_ijk, factor)
    centres = coarse_grid.index_to_world(coarse.site_ijk)
    unary = data_costs(strand_samples, centres, d_max, escale(coarse_grid.spacing))
    return coarse, MRFProblem(unary, fields, coarse.edges, smooth)


def _band(coarse: SiteGraph, coarse_labels, sites: SiteGraph, factor: int, width: float):
    """(N_fine,) bool: fine sites whose block is within ``width`` coarse voxels of a coarse
    label boundary."""
    p, q = coarse.edges[:, 0], coarse.edges[:, 1]
    cut = coarse_labels[p] != coarse_labels[q]
    boundary = np.zeros(coarse.site_id.shape, dtype=bool)
    for end in (p[cut], q[cut]):
        boundary[tuple(coarse.site_ijk[end].T)] = True
    if not boundary.any():
        return np.zeros(sites.n_sites, dtype=bool)
    near = ndimage.distance_transform_edt(~boundary) <= width
    return near[tuple((sites.site_ijk // factor).T)]


def _fold_fixed(problem_unary, band_fields, sites, in_band, band_index, labels, directions, sm):
    """Add V_pq(l, b) of every edge from a band site p to a fixed site q (label b) to p's
    unary cost of each label l."""
    p, q = sites.edges[:, 0], sites.edges[:, 1]
    cross = in_band[p] != in_band[q]
    inner = np.where(in_band[p[cross]], p[cross], q[cross])
    fixed = np.where(in_band[p[cross]], q[cross], p[cross])
    if inner.size == 0:
        return
    bl = labels[fixed]
    f_fixed = _gather_labelled(directions, bl, sites.site_ijk[fixed], np.empty((bl.size, 3)))
    row = band_index[inner]
    c0, c1, c2 = (sm.pair_factor * float(c) for c in sm.costs)
    n = problem_unary.shape[0]
    for lab in range(problem_unary.shape[1]):
        dot = np.einsum("ij,ij->i", band_fields[lab][row], f_fixed)
        if not sm.signed:
            dot = np.abs(dot)
        cost = np.where(bl == lab, c0, np.where(dot > sm.tau, c1, c2))
        problem_unary[:, lab] += np.bincount(row, weights=cost, minlength=n)


FORBIDDEN = 1e15  # unary cost of a label out of a band site's reach (never chosen)


def _allowed_labels(ijk, coarse: SiteGraph, coarse_labels, factor: int, width: float):
    """(N, K) bool: label l is allowed at the band sites whose block lies within ``width``
    coarse voxels of the coarse region of l (the coarse solve ruled out the others; the
    α-expansions of the band then only touch the sites near α's region, and the max-flow
    graphs stay small). Forbidden labels get the unary cost FORBIDDEN."""
    blocks = tuple((ijk // factor).T)
    n_labels = int(coarse_labels.max()) + 1 if coarse_labels.size else 0
    allowed = np.zeros((ijk.shape[0], n_labels), dtype=bool)
    for lab in range(n_labels):
        region = np.zeros(coarse.site_id.shape, dtype=bool)
        region[tuple(coarse.site_ijk[coarse_labels == lab].T)] = True
        if region.any():
            allowed[:, lab] = (ndimage.distance_transform_edt(~region) <= width)[blocks]
    return allowed


def _band_problem(sites, in_band, labels, directions, strands, grid, sm, d_max, es, allowed):
    """The MRF of the band sites with the fixed neighbours folded in; and the band ids.
    ``allowed(ijk)`` gives the (N_band, K) allowed labels, or is None (all)."""
    idx = np.flatnonzero(in_band)
    band_index = np.full(sites.n_sites, -1, dtype=np.int64)
    band_index[idx] = np.arange(idx.size)
    ijk = sites.site_ijk[idx]
    fields = _site_fields(directions, ijk)
    mask = None if allowed is None else allowed(ijk)
    if mask is not None and mask.shape[1] < len(strands):
        mask = np.pad(mask, ((0, 0), (0, len(strands) - mask.shape[1])))
    centres = grid.index_to_world(ijk)
    unary = data_costs(strands, centres, d_max, es(grid.spacing), mask=mask, fill=FORBIDDEN)
    _fold_fixed(unary, fields, sites, in_band, band_index, labels, directions, sm)
    p, q = sites.edges[:, 0], sites.edges[:, 1]
    inside = in_band[p] & in_band[q]
    edges = np.stack([band_index[p[inside]], band_index[q[inside]]], axis=1)
    return MRFProblem(unary, fields, edges, sm, allowed=mask), idx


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
    strand_samples : K arrays (n, 3) float, mm; each label's best-matching strand S_k.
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
        band solve (one KD-tree query per site).
    restrict_labels : in the band solve, allow a label only at the sites within
        ``band_coarse_vox`` coarse voxels of its coarse region (the labels farther away
        were ruled out by the coarse solve); keeps every band α-expansion local.
    label_reach : with ``restrict_labels``, the distance in coarse voxels from a label's
        coarse region within which it is allowed (default ``band_coarse_vox``).

    Returns
    -------
    CombineResult; ``report`` holds ``sites``, ``edges`` (fine), ``coarse_sites``,
    ``coarse_edges``, ``band_sites``, ``band_edges``, ``coarse`` and ``band``
    (ExpansionReport), ``energy_upsampled`` and ``energy`` (fine Eq. 3, if requested) and
    ``seconds`` per stage.
    """
    sm = Smoothness() if smooth is None else smooth
    n_labels = len(strand_samples)

    def es(h):
        return h / reference_mm if grid_scale else 1.0

    solve = {"max_cycles": max_cycles, "tol": tol}
    t = {"start": time.perf_counter()}
    sites = build_sites(np.asarray(occupancies, dtype=bool), head_inside, dilate_vox)
    t["sites"] = time.perf_counter()
    rep: dict = {"sites": sites.n_sites, "edges": int(sites.edges.shape[0])}
    labels = _solve_coarse(
        sites, directions, strand_samples, grid, factor, sm, d_max, es, solve, rep
    )
    t["coarse"] = time.perf_counter()
    reach = band_coarse_vox if label_reach is None else label_reach
    rep["_band_width"] = (band_coarse_vox, reach)
    labels = _solve_band(
        sites,
        labels,
        directions,
        strand_samples,
        grid,
        sm,
        d_max,
        es,
        solve,
        rep,
        restrict_labels,
    )
    t["band"] = time.perf_counter()
    in_band = rep.pop("_in_band", None)
    if report_energy:
        ekw = dict(smooth=sm, d_max=d_max, e_scale=es(grid.spacing))
        _report_energy(rep, sites, in_band, labels, directions, strand_samples, grid, ekw)
    t["energy"] = time.perf_counter()
    vol = label_volume(sites, labels, n_labels)
    direction, occ = combined_outputs(vol, directions, occupancies)
    t["outputs"] = time.perf_counter()
    names = list(t)
    rep["seconds"] = {b: t[b] - t[a] for a, b in zip(names[:-1], names[1:], strict=True)}
    rep["seconds"]["total"] = t["outputs"] - t["start"]
    return CombineResult(vol, direction, occ, rep)


def _report_energy(rep, sites, in_band, labels, directions, strands, grid, ekw) -> None:
    """rep["energy_upsampled"], rep["energy"]: the fine Eq. 3 before and after the band
    solve. With a band: the energy of the sites off the band and their edges (constant) plus
    the band problem's initial and final energies (whose unaries hold the edges across)."""
    band = rep.get("band")
    if band is None or in_band is None:
        rep["energy_upsampled"] = rep["energy"] = fine_energy(
            sites, labels, directions, strands, grid, **ekw
        )
        return
    off = fine_energy(sites, labels, directions, strands, grid, **ekw, mask=~in_band)
    rep["energy_upsampled"] = off + band.initial_energy
    rep["energy"] = off + band.energy


def _solve_coarse(sites, directions, strands, grid, factor, sm, d_max, es, solve, rep):
    """Coarse solve and nearest upsampling: (N_fine,) int64 labels; fills ``rep``."""
    if sites.n_sites == 0:
        rep.update(coarse_sites=0, coarse_edges=0, coarse=None)
        return np.zeros(0, dtype=np.int64)
    coarse, problem = _coarse_problem(sites, directions, strands, grid, factor, sm, d_max, es)
    coarse_labels, report = alpha_expansion(problem, **solve)
    rep.update(coarse_sites=coarse.n_sites, coarse_edges=int(coarse.edges.shape[0]))
    rep["coarse"] = report
    parent = coarse.site_id[tuple((sites.site_ijk // factor).T)]
    rep["_coarse"] = (coarse, coarse_labels, factor)
    return coarse_labels[parent]


def _solve_band(sites, labels, directions, strands, grid, sm, d_max, es, solve, rep, restrict):
    """Band re-solve at the fine level; returns the final (N_fine,) labels; fills ``rep``."""
    coarse_info = rep.pop("_coarse", None)
    width, reach = rep.pop("_band_width")
    if coarse_info is None or coarse_info[2] == 1:  # no sites, or already solved at 1:1
        rep.update(band_sites=0, band_edges=0, band=None)
        return labels
    coarse, coarse_labels, factor = coarse_info
    in_band = _band(coarse, coarse_labels, sites, factor, width)
    rep["band_sites"] = int(in_band.sum())
    if not in_band.any():
        rep.update(band_edges=0, band=None)
        return labels
    allowed = None
    if restrict:

        def allowed(ijk):
            return _allowed_labels(ijk, coarse, coarse_labels, factor, reach)

    problem, idx = _band_problem(
        sites, in_band, labels, directions, strands, grid, sm, d_max, es, allowed
    )
    rep["band_edges"] = int(problem.edges.shape[0])
    band_labels, report = alpha_expansion(problem, labels[idx], **solve)
    rep["band"] = report
    rep["_in_band"] = in_band
    labels = labels.copy()
    labels[idx] = band_labels
    return labels
