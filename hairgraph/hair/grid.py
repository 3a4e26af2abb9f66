"""Regular 3D voxel grids in frame H: index <-> world maps, trilinear sampling, block downsampling.

Convention: voxel ``(i, j, k)`` has its centre at ``origin + spacing * (i, j, k)`` (mm).
Grids built by :meth:`Grid.around` put voxel *faces* on multiples of ``align * spacing`` and
can be symmetric about the plane x = 0, so that mirroring a volume is a flip of axis 0 and
block-downsampling by ``align`` (2 mm -> 8 mm) keeps that symmetry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid.

    Attributes
    ----------
    origin : (3,) float64, mm; centre of voxel (0, 0, 0).
    spacing : float, mm; voxel edge length.
    dims : (3,) int64; (Nx, Ny, Nz).
    """

    origin: np.ndarray
    spacing: float
    dims: np.ndarray

    def __post_init__(self) -> None:
        origin = np.asarray(self.origin, dtype=np.float64).reshape(3)
        dims = np.asarray(self.dims, dtype=np.int64).reshape(3)
        if not self.spacing > 0:
            raise ValueError(f"Grid: spacing must be > 0, got {self.spacing}")
        if dims.min() < 1:
            raise ValueError(f"Grid: dims must be >= 1, got {dims.tolist()}")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "spacing", float(self.spacing))
        object.__setattr__(self, "dims", dims)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Grid):
            return NotImplemented
        return (
            self.spacing == other.spacing
            and np.array_equal(self.dims, other.dims)
            and np.allclose(self.origin, other.origin, rtol=0.0, atol=1e-9 * self.spacing)
        )

    __hash__ = None  # mutable numpy attributes

    @property
    def shape(self) -> tuple[int, int, int]:
        """(Nx, Ny, Nz) as a tuple of Python ints, for allocating volumes."""
        return tuple(int(d) for d in self.dims)

    @property
    def size(self) -> int:
        """Number of voxels."""
        return int(np.prod(self.dims))

    @property
    def upper(self) -> np.ndarray:
        """(3,) float64, mm; centre of the last voxel."""
        return self.origin + self.spacing * (self.dims - 1)

    @property
    def is_symmetric_x(self) -> bool:
        """True when the voxel centres are symmetric about x = 0 (mirroring = flip of axis 0)."""
        return bool(abs(self.origin[0] + self.upper[0]) <= 1e-6 * self.spacing)

    @classmethod
    def around(
        cls,
        points: np.ndarray,
        spacing: float,
        pad_mm: float = 10.0,
        symmetric_x: bool = True,
        align: int = 4,
    ) -> Grid:
        """Bounding-box grid of some points.

        Parameters
        ----------
        points : (..., 3) float, mm; e.g. head vertices and hair strands together.
        spacing : voxel size, mm.
        pad_mm : margin added on every side, mm.
        symmetric_x : make the grid symmetric about x = 0 (needed by :func:`mirror_field`).
        align : the box corners are snapped outward to multiples of ``align * spacing``, so
            that ``downsample(align)`` tiles exactly and grids of different examples with the
            same spacing share one lattice (voxel faces on multiples of ``spacing``).

        Returns
        -------
        Grid with every dim a multiple of ``align``.
        """
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if pts.shape[0] == 0:
            raise ValueError("Grid.around: no points given")
        if not np.isfinite(pts).all():
            raise ValueError("Grid.around: points contain NaN or inf")
        if align < 1:
            raise ValueError(f"Grid.around: align must be >= 1, got {align}")
        block = spacing * align
        lo, hi = point_bounds(pts)
        lo, hi = lo - pad_mm, hi + pad_mm
        if symmetric_x:
            half = max(abs(lo[0]), abs(hi[0]))
            lo[0], hi[0] = -half, half
        lo = np.floor(lo / block) * block
        hi = np.ceil(hi / block) * block
        hi = np.maximum(hi, lo + block)
        dims = np.rint((hi - lo) / spacing).astype(np.int64)
        return cls(origin=lo + 0.5 * spacing, spacing=spacing, dims=dims)

    def world_to_index(self, points: np.ndarray) -> np.ndarray:
        """Continuous voxel coordinates of world points.

        Parameters
        ----------
        points : (..., 3) float, mm.

        Returns
        -------
        (..., 3) float64; integer values are voxel centres.
        """
        return (np.asarray(points, dtype=np.float64) - self.origin) / self.spacing

    def index_to_world(self, index: np.ndarray) -> np.ndarray:
        """World positions (mm) of continuous or integer voxel coordinates ``(..., 3)``."""
        return self.origin + self.spacing * np.asarray(index, dtype=np.float64)

    def voxel_centres(self) -> np.ndarray:
        """(Nx, Ny, Nz, 3) float64, mm; every voxel centre (memory-heavy on big grids)."""
        axes = [self.origin[a] + self.spacing * np.arange(self.dims[a]) for a in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def axis_coords(self, axis: int) -> np.ndarray:
        """(N_axis,) float64, mm; voxel-centre coordinates along one axis."""
        return self.origin[axis] + self.spacing * np.arange(self.dims[axis])

    def trilinear(self, volume: np.ndarray, points: np.ndarray, fill: float = 0.0) -> np.ndarray:
        """Trilinear interpolation of a scalar or vector volume at world points.

        A point is inside when its voxel coordinates lie in ``[0, N - 1]`` on every axis
        (the box spanned by the voxel centres); outside points get ``fill``.

        Parameters
        ----------
        volume : (Nx, Ny, Nz) or (Nx, Ny, Nz, C) numeric array on this grid.
        points : (..., 3) float, mm.
        fill : value for points outside the grid.

        Returns
        -------
        (...) or (..., C), dtype float32 for float32/int/bool volumes, float64 for float64.
        """
        vol = np.asarray(volume)
        if tuple(vol.shape[:3]) != self.shape or vol.ndim not in (3, 4):
            raise ValueError(
                f"Grid.trilinear: volume shape {vol.shape} does not match grid {self.shape}"
            )
        pts = np.asarray(points)
        lead = pts.shape[:-1]
        out_dtype = np.float64 if vol.dtype == np.float64 else np.float32
        vals = vol.reshape(self.size, -1)
        if vals.dtype != out_dtype:
            vals = vals.astype(out_dtype)
        u = self.world_to_index(pts.reshape(-1, 3)).astype(out_dtype)
        res = trilinear_index(vals, self.dims, u, fill)
        if vol.ndim == 3:
            return res[:, 0].reshape(lead)
        return res.reshape(lead + (vol.shape[3],))

    def downsample(self, factor: int) -> Grid:
        """The coarse grid whose voxel (I, J, K) is the block of ``factor**3`` fine voxels
        starting at fine voxel ``factor * (I, J, K)`` (dims rounded up)."""
        if factor < 1:
            raise ValueError(f"Grid.downsample: factor must be >= 1, got {factor}")
        dims = -(-self.dims // factor)
        origin = self.origin + 0.5 * (factor - 1) * self.spacing
        return Grid(origin=origin, spacing=self.spacing * factor, dims=dims)

    def crop(self, lo: np.ndarray, shape: np.ndarray) -> Grid:
        """Sub-grid starting at integer voxel ``lo (3,)`` with dims ``shape (3,)``."""
        lo = np.asarray(lo, dtype=np.int64)
        return Grid(origin=self.index_to_world(lo), spacing=self.spacing, dims=shape)


def point_bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo (3,), hi (3,)) float64 of points (N, 3), per column: numpy's ``min(axis=0)`` walks
    an (N, 3) array 15 times slower (60 ms for a million strand points)."""
    pts = np.asarray(points).reshape(-1, 3)
    lo = np.array([pts[:, a].min() for a in range(3)], dtype=np.float64)
    hi = np.array([pts[:, a].max() for a in range(3)], dtype=np.float64)
    return lo, hi


def corner_offsets(dims: np.ndarray) -> np.ndarray:
    """(8,) int64 flat-index offsets of the 8 cell corners, in (dx, dy, dz) binary order
    (corner c = 4 dx + 2 dy + dz) for a C-ordered (Nx, Ny, Nz) volume. On an axis of size 1
    the upper corner is the lower one."""
    dims = np.asarray(dims, dtype=np.int64)
    d = np.array([[a, b, c] for a in (0, 1) for b in (0, 1) for c in (0, 1)], dtype=np.int64)
    d[:, dims == 1] = 0
    return d @ np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)


def cell_of(dims: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell lookup for continuous voxel coordinates.

    Parameters
    ----------
    dims : (3,) int grid dims.
    u : (N, 3) float voxel coordinates.

    Returns
    -------
    base : (N,) int64 flat index of the lower corner (valid for every point).
    frac : (N, 3) float fractional position inside the cell, in [0, 1].
    inside : (N,) bool, u in [0, N - 1] on every axis.
    """
    base, frac, inside = cell_of_columns(dims, u.T)
    return base, frac.T, inside


def cell_of_columns(
    dims: np.ndarray,
    u: np.ndarray,
    frac: np.ndarray | None = None,
    floor: np.ndarray | None = None,
    index: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cell lookup for voxel coordinates stored as columns, optionally into work buffers
    (the core of :func:`cell_of`, for hot loops that keep points as (3, N) arrays).

    Parameters
    ----------
    dims : (3,) int grid dims.
    u : (3, N) float voxel coordinates (any strides; not modified).
    frac : optional (3, N) buffer, dtype of ``u``, not aliasing ``u``: receives the result.
    floor : optional (3, N) scratch buffer, dtype of ``u``.
    index : optional (3, N) int64 scratch buffer.

    Returns
    -------
    base : (N,) int64 flat index of the lower corner (valid for every point; C order).
    frac : (3, N) fractional position inside the cell, in [0, 1] (the ``frac`` buffer if
        given); a point outside the grid is clamped onto its border first.
    inside : (N,) bool, u in [0, N - 1] on every axis.
    """
    dims = np.asarray(dims, dtype=np.int64)
    hi = (dims - 1).astype(u.dtype)[:, None]
    uc = np.clip(u, 0, hi, out=frac)
    inside = (uc == u).all(axis=0)
    fl = np.floor(uc, out=floor)
    np.minimum(fl, np.maximum(hi - 1, 0), out=fl)
    frac = np.subtract(uc, fl, out=uc)
    if index is None:
        index = fl.astype(np.int64)
    else:
        np.copyto(index, fl, casting="unsafe")
    base = index[0] * dims[1]
    base += index[1]
    base *= dims[2]
    base += index[2]
    return base, frac, inside


def nearest_corner(frac: np.ndarray) -> np.ndarray:
    """(N,) int64 number (order of :func:`corner_offsets`) of the cell corner nearest to each
    of the (3, N) fractional positions ``frac`` (ties at 0.5 go to the upper corner)."""
    return np.array([4, 2, 1]) @ (frac >= 0.5)


def trilinear_weights(frac: np.ndarray) -> np.ndarray:
    """(N, 8) weights of the 8 cell corners (order of :func:`corner_offsets`) from (N, 3)."""
    fx, fy, fz = frac[:, 0], frac[:, 1], frac[:, 2]
    gx, gy, gz = 1 - fx, 1 - fy, 1 - fz
    w = np.empty((frac.shape[0], 8), dtype=frac.dtype)
    for c, (a, b) in enumerate(((gx, gy), (gx, fy), (fx, gy), (fx, fy))):
        ab = a * b
        np.multiply(ab, gz, out=w[:, 2 * c])
        np.multiply(ab, fz, out=w[:, 2 * c + 1])
    return w


def lerp_corners(corners: np.ndarray, frac: np.ndarray) -> np.ndarray:
    """Trilinear blend of cell corners: separable lerps along z, then y, then x.

    Parameters
    ----------
    corners : (8, N, C) corner values, corner-major in the order of :func:`corner_offsets`.
    frac : (N, 3) fractional position in the cell, in [0, 1], dtype of ``corners``.

    Returns
    -------
    (N, C) in the dtype of ``corners``.
    """
    return lerp_corners_into(corners, frac[:, 0:1], frac[:, 1:2], frac[:, 2:3])


def lerp_corners_into(
    corners: np.ndarray,
    fx: np.ndarray,
    fy: np.ndarray,
    fz: np.ndarray,
    cz: np.ndarray | None = None,
    cy: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """The separable lerps of :func:`lerp_corners` on any layout, optionally into work buffers
    (``a + f (b - a)`` along z, then y, then x).

    Parameters
    ----------
    corners : (8, ...) corner values, corner-major in the order of :func:`corner_offsets`.
    fx, fy, fz : fractional positions broadcastable to ``corners[0]`` (...), dtype of
        ``corners``; e.g. (N, 1) for (8, N, C) corners, or frac repeated per channel
        (N * C,) for (8, N * C) corners (contiguous inner loops: faster for small C).
    cz : optional (4, ...) buffer; cy : optional (2, ...) buffer; out : optional (...)
        buffer for the result; all of the dtype of ``corners``.

    Returns
    -------
    (...) blended values (``out`` if given).
    """
    cz = np.subtract(corners[1::2], corners[0::2], out=cz)
    cz *= fz
    cz += corners[0::2]
    cy = np.subtract(cz[1::2], cz[0::2], out=cy)
    cy *= fy
    cy += cz[0::2]
    out = np.subtract(cy[1], cy[0], out=out)
    out *= fx
    out += cy[0]
    return out


def trilinear_index(
    values: np.ndarray, dims: np.ndarray, u: np.ndarray, fill: float = 0.0
) -> np.ndarray:
    """Trilinear interpolation on a flattened volume at voxel coordinates: THE sampler of the
    hair library (grids, SDFs, orientation fields all sample through it).

    Parameters
    ----------
    values : (Nx*Ny*Nz, C) float, the volume flattened in C order.
    dims : (3,) int.
    u : (N, 3) float voxel coordinates; the cell arithmetic runs in u's precision.
    fill : value for points outside ``[0, N - 1]^3``.

    Returns
    -------
    (N, C) with the dtype of ``values``.
    """
    dims = np.asarray(dims, dtype=np.int64)
    base, frac, inside = cell_of(dims, u)
    corners = np.take(values, corner_offsets(dims)[:, None] + base[None, :], axis=0)  # (8, N, C)
    out = lerp_corners(corners, frac.astype(values.dtype, copy=False))
    out[~inside] = fill
    return out


def _pad_to_multiple(volume: np.ndarray, factor: int) -> np.ndarray:
    pad = [(0, (-s) % factor) for s in volume.shape[:3]] + [(0, 0)] * (volume.ndim - 3)
    return np.pad(volume, pad) if any(p[1] for p in pad) else volume


def _blocks(volume: np.ndarray, factor: int) -> np.ndarray:
    v = _pad_to_multiple(volume, factor)
    nx, ny, nz = (s // factor for s in v.shape[:3])
    return v.reshape((nx, factor, ny, factor, nz, factor) + v.shape[3:])


def block_sum(volume: np.ndarray, factor: int) -> np.ndarray:
    """Sum over ``factor**3`` blocks of a (Nx, Ny, Nz[, C]) volume (zero padding at the high
    end), shape ceil(N / factor). Bool inputs count; float32 stays float32."""
    v = np.asarray(volume)
    dtype = np.float32 if v.dtype in (np.float32, np.float16) else None
    if v.dtype == bool:
        dtype = np.int32
    return _blocks(v, factor).sum(axis=(1, 3, 5), dtype=dtype)


def block_mean(volume: np.ndarray, factor: int) -> np.ndarray:
    """Mean over ``factor**3`` blocks (padding voxels are not counted), float32."""
    v = np.asarray(volume)
    total = block_sum(v.astype(np.float32, copy=False), factor)
    count = block_sum(np.ones(v.shape[:3], dtype=np.float32), factor)
    if v.ndim == 4:
        count = count[..., None]
    return (total / count).astype(np.float32)


def block_any(mask: np.ndarray, factor: int) -> np.ndarray:
    """Logical OR over ``factor**3`` blocks of a (Nx, Ny, Nz) bool volume."""
    return _blocks(np.asarray(mask, dtype=bool), factor).any(axis=(1, 3, 5))


def block_fraction(mask: np.ndarray, factor: int) -> np.ndarray:
    """Fraction of True voxels per ``factor**3`` block (padding not counted), float32."""
    return block_mean(np.asarray(mask, dtype=np.float32), factor)
