"""3D orientation fields from strands (ALGORITHMS §1.3), harmonic diffusion into the volume
(§1.4), hair occupancy, mirroring (§1.6), 8 mm previews and compact int8/bit-packed arrays.

All volumes live on a :class:`~hairgraph.hair.grid.Grid` (frame H, mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import distance_transform_edt
from scipy.sparse.linalg import LinearOperator, cg

from hairgraph.hair.grid import (
    Grid,
    block_any,
    block_fraction,
    block_sum,
)
from hairgraph.hair.morphology import dilate_ball, erode_ball
from hairgraph.hair.morphology import fill_holes as fill_background_holes

DIFFUSIONS = ("coarse_to_fine", "harmonic", "nearest", "none")
_COMPILED_NORMALIZE = 1 << 16  # elements from which normalize runs compiled
FINE_SWEEPS, FINE_OMEGA = 30, 1.8  # relaxation of coarse_to_fine_fill (see its docstring)
COARSEST_VOXELS = 1 << 12  # coarse_to_fine_fill solves grids this small exactly


@dataclass(eq=False)
class OrientationField:
    """A directed 3D orientation field with its hair volume.

    Attributes
    ----------
    grid : the voxel grid.
    direction : (Nx, Ny, Nz, 3) float32; unit vectors (root -> tip), or zeros where undefined.
    occupancy : (Nx, Ny, Nz) bool; hair volume (growth stops outside it).
    known : (Nx, Ny, Nz) bool; voxels whose direction came from strands (the set K of §1.3).
    coherence : (Nx, Ny, Nz) float32 in [0, 1]; ||sum w t|| / sum w of the splat (0 where no
        strand passed).
    """

    grid: Grid
    direction: np.ndarray
    occupancy: np.ndarray
    known: np.ndarray
    coherence: np.ndarray

    def __post_init__(self) -> None:
        shape = self.grid.shape
        checks = (
            ("direction", self.direction, shape + (3,)),
            ("occupancy", self.occupancy, shape),
            ("known", self.known, shape),
            ("coherence", self.coherence, shape),
        )
        for name, arr, want in checks:
            if tuple(np.shape(arr)) != want:
                raise ValueError(f"OrientationField: {name} has shape {np.shape(arr)}, want {want}")

    def to_arrays(self, margin: int = 2) -> dict[str, np.ndarray]:
        """Compact arrays for ``np.savez_compressed``.

        The volumes are cropped to the bounding box of the occupancy (of ``known`` if the
        occupancy is empty) grown by ``margin`` voxels. Direction is stored as int8 (x127,
        angle error <= 0.5 deg), occupancy and known with ``np.packbits``, coherence as uint8
        (x255). Outside the crop, :meth:`from_arrays` restores zero direction and empty masks.

        Returns
        -------
        dict with ``origin (3,) float64``, ``spacing () float64``, ``dims (3,) int64``,
        ``crop_lo (3,) int64``, ``crop_shape (3,) int64``, ``direction (cx, cy, cz, 3) int8``,
        ``occupancy``, ``known`` (packed uint8) and ``coherence (cx, cy, cz) uint8``.
        """
        lo, shape = _crop_box(self.occupancy if self.occupancy.any() else self.known, margin)
        sl = tuple(slice(int(a), int(a + n)) for a, n in zip(lo, shape, strict=True))
        d = np.clip(np.rint(self.direction[sl] * 127.0), -127, 127).astype(np.int8)
        c = np.clip(np.rint(self.coherence[sl] * 255.0), 0, 255).astype(np.uint8)
        return {
            "origin": self.grid.origin.copy(),
            "spacing": np.float64(self.grid.spacing),
            "dims": self.grid.dims.copy(),
            "crop_lo": lo,
            "crop_shape": shape,
            "direction": d,
            "occupancy": np.packbits(self.occupancy[sl].ravel()),
            "known": np.packbits(self.known[sl].ravel()),
            "coherence": c,
        }

    @classmethod
    def from_arrays(cls, arrays) -> OrientationField:
        """Inverse of :meth:`to_arrays` (accepts a dict or an ``np.load`` result).

        Direction is dequantised and renormalised to unit length (zeros stay zero).
        """
        keys = ("origin", "spacing", "dims", "crop_lo", "crop_shape", "direction")
        keys += ("occupancy", "known", "coherence")
        for k in keys:
            if k not in arrays:
                raise ValueError(f"OrientationField.from_arrays: missing array '{k}'")
        grid = Grid(
            origin=np.asarray(arrays["origin"]),
            spacing=float(arrays["spacing"]),
            dims=np.asarray(arrays["dims"]),
        )
        lo = np.asarray(arrays["crop_lo"], dtype=np.int64)
        shape = np.asarray(arrays["crop_shape"], dtype=np.int64)
        if (lo < 0).any() or (lo + shape > grid.dims).any():
            raise ValueError("OrientationField.from_arrays: crop box lies outside the grid")
        n = int(np.prod(shape))
        crop = tuple(int(s) for s in shape)
        sl = tuple(slice(int(a), int(a + s)) for a, s in zip(lo, shape, strict=True))
        d8 = np.asarray(arrays["direction"])
        if d8.shape != crop + (3,):
            raise ValueError(
                f"OrientationField.from_arrays: direction has shape {d8.shape}, want {crop + (3,)}"
            )
        direction = np.zeros(grid.shape + (3,), dtype=np.float32)
        direction[sl] = normalize(d8.astype(np.float32))
        occ = np.zeros(grid.shape, dtype=bool)
        known = np.zeros(grid.shape, dtype=bool)
        for name, dst in (("occupancy", occ), ("known", known)):
            bits = np.unpackbits(np.asarray(arrays[name], dtype=np.uint8), count=n)
            dst[sl] = bits.reshape(crop).astype(bool)
        coherence = np.zeros(grid.shape, dtype=np.float32)
        coherence[sl] = np.asarray(arrays["coherence"], dtype=np.float32) / 255.0
        return cls(grid, direction, occ, known, coherence)


def normalize(v: np.ndarray, eps: float = 1e-8, in_place: bool = False) -> np.ndarray:
    """Unit vectors along the last axis of ``v (..., 3)``; vectors shorter than ``eps`` -> 0.
    ``in_place``: overwrite ``v`` itself when it is a C-contiguous float array (returned)."""
    v = np.asarray(v)
    if v.size >= _COMPILED_NORMALIZE and v.dtype in (np.float32, np.float64):
        from hairgraph.hair.field_kernels import unit_vectors

        flat = np.ascontiguousarray(v).reshape(-1, 3)
        out = flat if in_place else np.empty_like(flat)
        unit_vectors(flat, eps, out)  # one pass: 10 M voxels in 0.05 s instead of 0.4 s
        return out.reshape(v.shape)
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    return np.divide(v, n, out=np.zeros_like(v), where=n > eps)


def _crop_box(mask: np.ndarray, margin: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo (3,), shape (3,)) of a mask grown by ``margin``, clipped to the grid."""
    if not mask.any():
        return np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.int64)
    lo, hi = [], []
    for axis in range(3):
        other = tuple(a for a in range(3) if a != axis)
        idx = np.flatnonzero(mask.any(axis=other))
        lo.append(max(int(idx[0]) - margin, 0))
        hi.append(min(int(idx[-1]) + 1 + margin, mask.shape[axis]))
    lo_a, hi_a = np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64)
    return lo_a, hi_a - lo_a


def strand_segments(
    points: np.ndarray, counts: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """Segment starts and ends of strands.

    Parameters
    ----------
    points : (S, n, 3) float, mm; or (P, 3) with ``counts``.
    counts : (S,) int vertex counts (CSR layout), or None for fixed-n input.

    Returns
    -------
    a, b : (M, 3) float64, mm; the segments (x_j, x_{j+1}) of every strand, root -> tip.
    """
    pts = np.asarray(points, dtype=np.float64)
    if counts is None:
        if pts.ndim != 3 or pts.shape[-1] != 3:
            raise ValueError(f"strands: points must be (S, n, 3) without counts, got {pts.shape}")
        return pts[:, :-1].reshape(-1, 3), pts[:, 1:].reshape(-1, 3)
    pts = pts.reshape(-1, 3)
    counts = np.asarray(counts, dtype=np.int64)
    if counts.sum() != pts.shape[0] or (counts < 0).any():
        raise ValueError(
            f"strands: counts sum to {counts.sum()} but there are {pts.shape[0]} points"
        )
    keep = np.ones(max(pts.shape[0] - 1, 0), dtype=bool)
    ends = np.cumsum(counts)[:-1] - 1  # last vertex of every strand but the final one
    keep[ends[(ends >= 0) & (ends < keep.size)]] = False
    j = np.flatnonzero(keep)
    return pts[j], pts[j + 1]


def splat_strands(
    points: np.ndarray,
    counts: np.ndarray | None,
    grid: Grid,
    max_piece_mm: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Directed trilinear splat of strand tangents (§1.3).

    Every segment is cut into pieces of at most ``max_piece_mm`` (default: one voxel; each
    piece spreads over the 8 corners of its cell, so pieces up to a voxel long lose nothing
    but cost half as much as half-voxel pieces).
    Each piece deposits its unit tangent t at its midpoint c onto the 8 corners q of c's
    cell: ``V[q] += w_q * a * t`` and ``W[q] += w_q * a``, with the trilinear weights w_q and
    ``a = piece length / max_piece_mm``, which makes W a strand-length density (one unit per
    voxel length of strand) that does not depend on how densely strands are sampled. Pieces
    outside the grid are ignored.

    Parameters
    ----------
    points : (S, n, 3) float, mm; or (P, 3) with ``counts``.
    counts : (S,) int or None.
    grid : target grid.
    max_piece_mm : longest piece, mm.

    Returns
    -------
    V : (Nx, Ny, Nz, 3) float32, summed weighted tangents.
    W : (Nx, Ny, Nz) float32, summed weights.

    The pieces are deposited by a compiled loop (``field_kernels.splat_segments``), summed in
    float32: 10,000 strands × 100 samples in about 0.3 s, where np.bincount over the 8
    corners of every piece took 3 s and 0.8 GB of temporaries.
    """
    piece = grid.spacing if max_piece_mm is None else float(max_piece_mm)
    if piece <= 0:
        raise ValueError(f"splat_strands: max_piece_mm must be > 0, got {piece}")
    acc = splat_sums(points, counts, grid, piece)
    return (np.ascontiguousarray(acc[:, :3]).reshape(grid.shape + (3,)),
            np.ascontiguousarray(acc[:, 3]).reshape(grid.shape))


def splat_sums(points, counts, grid: Grid, piece_mm: float) -> np.ndarray:
    """(Nx·Ny·Nz, 4) float32: :func:`splat_strands`'s V (columns 0–2) and W (column 3) in
    one array, C order of the voxels, as the compiled splat accumulates them."""
    from hairgraph.hair.field_kernels import splat_segments

    a, b = strand_segments(points, counts)
    acc = np.zeros((grid.size, 4), dtype=np.float32)
    splat_segments(a, b, np.asarray(grid.origin, np.float64), float(grid.spacing),
                   np.asarray(grid.dims, np.int64), float(piece_mm), acc)
    return acc


def laplacian_system(
    unknown: np.ndarray, known: np.ndarray, values: np.ndarray
) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """7-point Laplacian on the unknown voxels, Dirichlet on the known ones, Neumann elsewhere.

    Row u reads ``deg_u x_u - sum_{unknown q ~ u} x_q = sum_{known q ~ u} v_q`` where deg_u
    counts the 6-neighbours that are known or unknown (neighbours outside both sets and
    outside the grid are left out: a zero-flux boundary).

    Parameters
    ----------
    unknown, known : (Nx, Ny, Nz) bool, disjoint.
    values : (Nx, Ny, Nz, C) float, Dirichlet values (read on ``known`` only).

    Returns
    -------
    A : (U, U) csr float64, symmetric; rows in C order of the unknown voxels.
    rhs : (U, C) float64.
    flat : (U,) int64 flat indices of the unknown voxels.
    """
    dims = np.array(unknown.shape, dtype=np.int64)
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    flat = np.flatnonzero(unknown)
    coords = np.stack(np.unravel_index(flat, unknown.shape), axis=1)
    nu = flat.size
    label = np.full(unknown.size, -1, dtype=np.int64)
    label[flat] = np.arange(nu)
    known_f = known.ravel()
    vals = values.reshape(unknown.size, -1)
    rhs = np.zeros((nu, vals.shape[1]), dtype=np.float64)
    deg = np.zeros(nu, dtype=np.float64)
    # Neighbour order -x, -y, -z, self, +z, +y, +x keeps each row's columns sorted.
    cols = np.full((nu, 7), -1, dtype=np.int64)
    cols[:, 3] = np.arange(nu)
    slots = [(0, -1, 0), (1, -1, 1), (2, -1, 2), (2, 1, 4), (1, 1, 5), (0, 1, 6)]
    for axis, sign, slot in slots:
        c = coords[:, axis] + sign
        ok = (c >= 0) & (c < dims[axis])
        nb = flat + sign * strides[axis]
        nb = np.where(ok, nb, 0)
        lab = np.where(ok, label[nb], -1)
        kn = ok & known_f[nb]
        cols[:, slot] = lab
        deg += (lab >= 0) | kn
        rhs[kn] += vals[nb[kn]]
    data = np.where(cols >= 0, -1.0, 0.0)
    data[:, 3] = deg
    keep = cols >= 0
    indptr = np.concatenate([[0], np.cumsum(keep.sum(axis=1))])
    A = sp.csr_matrix((data[keep], cols[keep], indptr), shape=(nu, nu))
    return A, rhs, flat


def harmonic_fill(
    values: np.ndarray,
    known: np.ndarray,
    band_vox: float | None = 15.0,
    rtol: float = 1e-3,
    maxiter: int = 500,
) -> tuple[np.ndarray, dict]:
    """Harmonic extension of a vector volume from the known voxels (§1.4).

    Solves the discrete Laplace equation on the unknown voxels within ``band_vox`` voxels of
    the known set (all of them when None) with the known values as Dirichlet data and a
    zero-flux boundary at the band edge, by Jacobi-preconditioned ``scipy.sparse.linalg.cg``
    in float32 (one matrix, one solve per component) started from the nearest known value
    (``distance_transform_edt(return_indices=True)``). Voxels beyond the band keep the
    nearest known value. The band keeps the solve small: the hair volume lies within ~1
    voxel of K, so a 30 mm band changes nothing that growth can see, and the default
    ``rtol=1e-3`` moves directions inside the hair by < 0.6 deg from the converged answer.

    Parameters
    ----------
    values : (Nx, Ny, Nz, C) float; read on ``known``.
    known : (Nx, Ny, Nz) bool.
    band_vox : band half-width in voxels, or None for the whole grid.
    rtol, maxiter : CG stopping rule (relative residual) and iteration cap per component.

    Returns
    -------
    filled : (Nx, Ny, Nz, C) float32; equals ``values`` on ``known``.
    info : dict with ``unknowns`` (int), ``iterations`` (list per component) and
        ``converged`` (bool).
    """
    values = np.asarray(values)
    known = np.asarray(known, dtype=bool)
    if values.shape[:3] != known.shape:
        raise ValueError(f"harmonic_fill: values {values.shape} and known {known.shape} differ")
    nc = values.shape[3]
    if not known.any():
        return np.zeros(values.shape, dtype=np.float32), {
            "unknowns": 0,
            "iterations": [0] * nc,
            "converged": True,
        }
    dist, inds = distance_transform_edt(~known, return_indices=True)
    nearest = np.ravel_multi_index(tuple(inds), known.shape)
    del inds
    filled = values.reshape(-1, nc)[nearest.ravel()].astype(np.float32)
    unknown = ~known if band_vox is None else (~known & (dist <= band_vox))
    del dist, nearest
    info = {"unknowns": int(unknown.sum()), "iterations": [], "converged": True}
    if info["unknowns"] == 0:
        info["iterations"] = [0] * nc
        return filled.reshape(values.shape), info
    A, rhs, flat = laplacian_system(unknown, known, values)
    # float32 halves the memory traffic of the (bandwidth-bound) CG; plenty for directions.
    A = A.astype(np.float32)
    inv_diag = (1.0 / A.diagonal()).astype(np.float32)
    M = LinearOperator(A.shape, matvec=lambda x: inv_diag * x.ravel(), dtype=np.float32)
    for c in range(nc):
        count = [0]

        def tick(_x, count=count):
            count[0] += 1

        b = rhs[:, c].astype(np.float32)
        x0 = filled[flat, c]
        x, status = cg(A, b, x0=x0, rtol=rtol, maxiter=maxiter, M=M, callback=tick)
        filled[flat, c] = x
        info["iterations"].append(count[0])
        info["converged"] &= status == 0
    return filled.reshape(values.shape), info


def coarse_to_fine_fill(
    values: np.ndarray,
    known: np.ndarray,
    band_vox: float | None = 6.0,
    sweeps: int = FINE_SWEEPS,
    omega: float = FINE_OMEGA,
    coarsest_voxels: int = COARSEST_VOXELS,
    overwrite: bool = False,
) -> np.ndarray:
    """Harmonic extension of a vector volume from the known voxels, coarse to fine (§1.4).

    A cascade of grids, each of 2³-voxel blocks of the one above (2 mm down to 32 mm for a
    database field of 10 M voxels): the known values are averaged into the blocks (a block
    is known if any of its voxels is), down to a grid of at most ``coarsest_voxels``, where
    :func:`harmonic_fill` solves the whole grid. Going back up, each level interpolates the
    coarser solution (trilinear, cell-centred) onto its unknown voxels and runs ``sweeps``
    symmetric over-relaxed Gauss–Seidel sweeps of its Laplace equation on the unknown voxels
    within ``band_vox`` voxels of its known set (the system :func:`harmonic_fill` solves with
    that band: Dirichlet on the known voxels, zero flux at the band's edge; a coarser
    level's band is as wide in mm plus one voxel). Known voxels keep their values; beyond
    the band the voxels keep the interpolated coarser solution (:func:`harmonic_fill` gives
    them the nearest known value instead). Each level's sweeps only need to remove the
    error of the interpolation, a few voxels long, so a few sweeps do what a single-grid
    iteration needs hundreds for.

    Against the full 2 mm solve (CG to a relative residual of 1e-3, the database's until
    this function; tests/test_database_tolerance.py, three styles): 0.015–0.017° mean inside
    the occupancy, and strands regrown through either field lie within 1 mm of each other
    (0.007–0.83 mm; the CG answer itself is 0.8 mm from the converged one on the long wavy
    style). On a long style's 10.5 M voxels about 2 s, where the 2 mm CG fill with its
    distance-transform start took 8.7 s.

    Parameters
    ----------
    values : (Nx, Ny, Nz, C) float; read on ``known``.
    known : (Nx, Ny, Nz) bool.
    band_vox : half-width of the band, voxels (None: every unknown voxel).
    sweeps, omega : sweeps per level and their over-relaxation (1: Gauss–Seidel).
    coarsest_voxels : the cascade stops at the first grid this small (or this one).
    overwrite : fill ``values`` itself when it is a C-contiguous float32 array (saves a
        copy of the volume).

    Returns
    -------
    (Nx, Ny, Nz, C) float32; equals ``values`` on ``known``.
    """
    from hairgraph.hair.field_kernels import block_mean_known, coarse_cells, prolong

    values = np.asarray(values)
    known = np.ascontiguousarray(known, dtype=bool)
    if values.shape[:3] != known.shape:
        raise ValueError(f"coarse_to_fine_fill: values {values.shape} and known "
                         f"{known.shape} differ")
    if not known.any():
        return np.zeros(values.shape, dtype=np.float32)
    if known.size <= coarsest_voxels:
        return harmonic_fill(values, known, band_vox=None)[0]
    filled = np.array(values, dtype=np.float32, order="C",
                      copy=None if overwrite else True)
    coarse = np.empty(tuple(-(-np.array(known.shape) // 2)) + values.shape[3:])
    count = block_mean_known(filled, known, 2, coarse)
    coarse_band = None if band_vox is None else 0.5 * band_vox + 1.0
    coarse = coarse_to_fine_fill(coarse, count > 0, coarse_band, sweeps, omega,
                                 coarsest_voxels)
    cells = tuple(coarse_cells(n, 2, c) for n, c in zip(known.shape, coarse.shape,
                                                           strict=False))
    prolong(coarse, cells, known, filled)
    _relax_band(filled, known, band_vox, sweeps, omega)
    return filled


def _relax_band(filled: np.ndarray, known: np.ndarray, band_vox: float | None, sweeps: int,
                omega: float) -> None:
    """The fine sweeps of :func:`coarse_to_fine_fill`, in place: the voxels that take part
    (known and band) gathered into one compact array in C order, each unknown one with the
    rows of its 6 neighbours, swept by ``field_kernels.relax``, scattered back."""
    from hairgraph.hair.field_kernels import band_system, relax

    band = ~known if band_vox is None else dilate_ball(known, band_vox) & ~known
    state = known.astype(np.uint8)
    state[band] = 2
    taking_part, rows, neighbours, count = band_system(state)
    values = np.zeros((taking_part.size + 1, filled.shape[-1]), dtype=np.float32)
    flat = filled.reshape(-1, filled.shape[-1])
    values[:-1] = flat[taking_part]
    relax(values, rows, neighbours, count, sweeps, omega)
    flat[taking_part] = values[:-1]


def occupancy_from_known(
    known: np.ndarray,
    dilate_vox: float = 3.0,
    erode_vox: float = 2.0,
    fill_holes: bool = True,
    head_inside: np.ndarray | None = None,
) -> np.ndarray:
    """Hair volume from the known set (§1.4 default).

    ``occ = erode(dilate(K, 3), 2)`` with Euclidean balls (radii in voxels), which closes the
    gaps between card layers and grows K by one voxel, then 3D hole filling, minus the head
    interior.

    Parameters
    ----------
    known : (Nx, Ny, Nz) bool.
    head_inside : (Nx, Ny, Nz) bool or None.

    Returns
    -------
    (Nx, Ny, Nz) bool.
    """
    known = np.asarray(known, dtype=bool)
    if not known.any():
        return np.zeros_like(known)
    dil = dilate_ball(known, dilate_vox)
    occ = erode_ball(dil, erode_vox) if erode_vox > 0 else dil
    if fill_holes:
        occ = fill_background_holes(occ)
    if head_inside is not None:
        if np.shape(head_inside) != known.shape:
            raise ValueError(
                f"occupancy: head_inside has shape {np.shape(head_inside)}, want {known.shape}"
            )
        occ &= ~np.asarray(head_inside, dtype=bool)
    return occ


def field_from_strands(
    points: np.ndarray,
    counts: np.ndarray | None,
    grid: Grid,
    w_min: float = 0.05,
    coherence_min: float = 0.3,
    head_inside: np.ndarray | None = None,
    diffusion: str = "coarse_to_fine",
    band_mm: float | None = 30.0,
    rtol: float = 1e-3,
    maxiter: int = 500,
    timings: dict | None = None,
) -> OrientationField:
    """Orientation field and hair volume of one hairstyle (§1.3 + §1.4).

    Splat -> known set ``K = {W > w_min and coherence > coherence_min}`` -> fill of the unknown
    voxels -> normalise -> occupancy.

    Parameters
    ----------
    points : (S, n, 3) float, mm, root first; or (P, 3) with ``counts``.
    counts : (S,) int or None.
    grid : target grid (2 mm in the paper).
    w_min, coherence_min : thresholds of the known set.
    head_inside : (Nx, Ny, Nz) bool head interior, removed from the occupancy.
    diffusion : ``"coarse_to_fine"`` (:func:`coarse_to_fine_fill` with a band of ``band_mm``:
        the database's), ``"harmonic"`` (the full Laplace solve of :func:`harmonic_fill`
        within ``band_mm`` of K, nearest known value beyond; ``band_mm=None`` solves on the
        whole grid; about 5 times slower), ``"nearest"`` (nearest known value everywhere) or
        ``"none"`` (zero outside K).
    rtol, maxiter : CG settings of the harmonic fill.
    timings : if given, receives the seconds of its stages: ``splat`` (with the known set),
        ``fill`` (with the normalisation) and ``occupancy``.

    Returns
    -------
    OrientationField (direction unit on and near the hair).
    """
    from hairgraph.hair.field_kernels import known_directions
    from hairgraph.timing import StageTimer

    lap = StageTimer(timings).lap

    if diffusion not in DIFFUSIONS:
        raise ValueError(f"field_from_strands: unknown diffusion '{diffusion}'")
    acc = splat_sums(points, counts, grid, grid.spacing)
    unit = np.empty(grid.shape + (3,), dtype=np.float32)
    coherence = np.empty(grid.shape, dtype=np.float32)
    known = np.empty(grid.shape, dtype=bool)
    known_directions(acc, w_min, coherence_min, unit.reshape(-1, 3), coherence.ravel(),
                     known.ravel())
    del acc
    lap("splat")
    band = None if band_mm is None else band_mm / grid.spacing
    if diffusion == "coarse_to_fine":
        filled = coarse_to_fine_fill(unit, known, band_vox=band, overwrite=True)
    elif diffusion == "harmonic":
        filled, _ = harmonic_fill(unit, known, band_vox=band, rtol=rtol, maxiter=maxiter)
    elif diffusion == "nearest":
        filled, _ = harmonic_fill(unit, known, band_vox=0.0)
    else:
        filled = unit
    direction = normalize(np.asarray(filled, dtype=np.float32), in_place=True)
    lap("fill")
    occ = occupancy_from_known(known, head_inside=head_inside)
    lap("occupancy")
    return OrientationField(grid, direction, occ, known, coherence)


def mirror_field(field: OrientationField) -> OrientationField:
    """Mirror image under M = diag(-1, 1, 1): F'(p) = M F(M p) (§1.6).

    Needs a grid symmetric about x = 0 (``Grid.around(..., symmetric_x=True)``), where the
    mirror is a flip of axis 0 with the x component negated.
    """
    if not field.grid.is_symmetric_x:
        raise ValueError("mirror_field: the grid is not symmetric about x = 0")
    direction = np.flip(field.direction, axis=0).copy()
    direction[..., 0] *= -1.0
    return OrientationField(
        field.grid,
        direction,
        np.flip(field.occupancy, axis=0).copy(),
        np.flip(field.known, axis=0).copy(),
        np.flip(field.coherence, axis=0).copy(),
    )


def downsample_field(
    field: OrientationField, factor: int = 4, occupancy: str = "fraction"
) -> OrientationField:
    """Coarse preview (2 mm -> 8 mm with ``factor=4``) on ``field.grid.downsample(factor)``.

    Direction: mean of the fine unit vectors in each block, renormalised; coherence: the
    length of that mean (1 when the block agrees). Occupancy: ``"fraction"`` marks a coarse
    voxel when at least half of its fine voxels are occupied (keeps the volume about the
    same), ``"any"`` when any is (a conservative superset). Known: any.
    """
    if occupancy not in ("fraction", "any"):
        raise ValueError(f"downsample_field: unknown occupancy rule '{occupancy}'")
    from hairgraph.hair.field_kernels import block_sums

    grid = field.grid.downsample(factor)
    blocks = np.stack(np.meshgrid(*[np.arange(d) for d in grid.dims], indexing="ij"),
                      axis=-1).reshape(-1, 3)
    total = block_sums(np.ascontiguousarray(field.direction, np.float32), blocks, factor)
    count = block_sum(np.ones(field.grid.shape, dtype=bool), factor).reshape(-1, 1)
    mean = (total / count).reshape(grid.shape + (3,))
    coherence = np.linalg.norm(mean, axis=-1).astype(np.float32)
    if occupancy == "fraction":
        occ = block_fraction(field.occupancy, factor) >= 0.5
    else:
        occ = block_any(field.occupancy, factor)
    return OrientationField(
        grid,
        normalize(mean).astype(np.float32),
        occ,
        block_any(field.known, factor),
        np.clip(coherence, 0.0, 1.0),
    )
