"""Binary morphology of voxel masks by Euclidean balls, as shifted ORs over the mask's box.

``dilate_ball(m, r)`` is ``distance_transform_edt(~m) <= r`` and ``erode_ball(m, r)`` is
``distance_transform_edt(m) > r`` (distances between voxel centres, the volume's outside
counting as neither), bit for bit, without the exact distance transform's feature pass: for
the small radii of the database's occupancy (3 and 2 voxels) and the MRF's sites (2) that is
about 20 times faster on a 2 mm grid (``tests/test_morphology.py`` checks the equalities).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ball", "bounding_box", "dilate_ball", "erode_ball", "fill_holes"]


def ball(radius: float) -> np.ndarray:
    """(2r+1,)*3 bool, r = floor(radius): the integer offsets within ``radius`` voxels."""
    r = int(np.floor(radius))
    d = np.arange(-r, r + 1)
    sq = d[:, None, None] ** 2 + d[None, :, None] ** 2 + d[None, None, :] ** 2
    return sq <= radius * radius + 1e-9


def _or_shifted(out: np.ndarray, src: np.ndarray, offset) -> None:
    """out[x] |= src[x - offset] for the voxels where x - offset lies in the volume."""
    dst, from_ = [], []
    for d, n in zip(offset, src.shape, strict=True):
        dst.append(slice(max(d, 0), n + min(d, 0)))
        from_.append(slice(max(-d, 0), n - max(d, 0)))
    out[tuple(dst)] |= src[tuple(from_)]


def dilate_ball(mask: np.ndarray, radius: float) -> np.ndarray:
    """Binary dilation of a (Nx, Ny, Nz) mask by the Euclidean ball of ``radius`` voxels
    (``ndimage.binary_dilation(mask, ball(radius))``, outside = False), as shifted ORs: the
    ball is a union of z-runs, one per (dx, dy) of its disc; the mask is dilated along z once
    per distinct run length, then shifted by each (dx, dy). Only the box of the mask grown by
    the radius is processed."""
    mask = np.asarray(mask, dtype=bool)
    out = np.zeros_like(mask)
    offsets = ball(radius)
    r = offsets.shape[0] // 2
    box = bounding_box(mask, r)
    if r == 0 or box is None:
        return mask.copy()
    src = mask[box]
    runs: dict[int, np.ndarray] = {0: src}
    for length in range(1, r + 1):  # z-dilation by +-length, cumulative
        z = runs[length - 1].copy()
        _or_shifted(z, src, (0, 0, length))
        _or_shifted(z, src, (0, 0, -length))
        runs[length] = z
    dst = np.zeros_like(src)
    for dx in range(-r, r + 1):
        for dy in range(-r, r + 1):
            column = offsets[dx + r, dy + r]
            if column.any():
                _or_shifted(dst, runs[int(column.sum()) // 2], (dx, dy, 0))
    out[box] = dst
    return out


def bounding_box(mask: np.ndarray, margin: int):
    """Slices of the bounding box of a mask grown by ``margin`` (clipped), None if empty."""
    box = []
    for axis in range(mask.ndim):
        other = tuple(a for a in range(mask.ndim) if a != axis)
        idx = np.flatnonzero(mask.any(axis=other))
        if idx.size == 0:
            return None
        box.append(slice(max(int(idx[0]) - margin, 0), int(idx[-1]) + 1 + margin))
    return tuple(box)


def erode_ball(mask: np.ndarray, radius: float) -> np.ndarray:
    """The voxels of ``mask`` farther than ``radius`` voxels from every voxel outside it
    (``distance_transform_edt(mask) > radius``): the complement of :func:`dilate_ball` of the
    complement."""
    return ~dilate_ball(~np.asarray(mask, dtype=bool), radius)


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` with every background region that does not reach the volume's faces filled
    (6-connected background): the voxels of ``scipy.ndimage.binary_fill_holes(mask)``, from
    one connected-component labelling of the background instead of its iterated dilation
    (about twice as fast on a database field)."""
    from scipy import ndimage

    mask = np.asarray(mask, dtype=bool)
    if mask.ndim == 0 or mask.size == 0:
        return mask.copy()
    labels, count = ndimage.label(~mask)
    reaches_face = np.zeros(count + 1, dtype=bool)
    for axis in range(mask.ndim):
        for end in (0, -1):
            reaches_face[np.take(labels, end, axis=axis)] = True
    reaches_face[0] = False  # label 0 is the mask itself
    return ~reaches_face[labels]
