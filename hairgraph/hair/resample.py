"""Arc-length resampling of strands, vectorised over strands."""

from __future__ import annotations

import numpy as np

from hairgraph.limits import check_allocation

#: Peak working bytes of :func:`resample_with_values`, per output point and per input point
#: (measured with tracemalloc on 10,000 x 100 and 2,000 x 500 strands, rounded up).
BYTES_PER_OUTPUT_POINT = 112
BYTES_PER_INPUT_POINT = 96


def resample_bytes(strands: int, input_points: int, samples: int) -> int:
    """Estimated peak bytes to resample ``strands`` strands of ``input_points`` points in all
    to ``samples`` points each (values such as widths included)."""
    return (int(strands) * int(samples) * BYTES_PER_OUTPUT_POINT
            + int(input_points) * BYTES_PER_INPUT_POINT)


def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length along each strand.

    Parameters
    ----------
    points : (S, n, 3) float, mm.

    Returns
    -------
    (S, n) float64, mm; column 0 is 0 and the last column is each strand's length.
    """
    d = np.diff(np.asarray(points, dtype=np.float64), axis=1)
    seg = np.sqrt(np.einsum("...i,...i->...", d, d))
    out = np.zeros(points.shape[:2], dtype=np.float64)
    np.cumsum(seg, axis=1, out=out[:, 1:])
    return out


def fixed_strand_lengths(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(S,) float64 mm: the length of each strand of ``points (S, n, 3)`` mm, 0 where
    ``valid (S,)`` is False."""
    d = np.diff(np.asarray(points, dtype=np.float64), axis=1)
    return np.where(valid, np.sqrt(np.einsum("snc,snc->sn", d, d)).sum(axis=1), 0.0)


def strand_lengths(points: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """(S,) float64 arc length of each strand of ``points (P, 3)`` in CSR layout ``counts``."""
    counts = np.asarray(counts, np.int64)
    if counts.size == 0:
        return np.zeros(0)
    d = np.diff(np.asarray(points, np.float64).reshape(-1, 3), axis=0)
    seg = np.sqrt(np.einsum("ij,ij->i", d, d))
    owner = np.repeat(np.arange(counts.size), counts)
    same = owner[1:] == owner[:-1]
    return np.bincount(owner[1:][same], seg[same], minlength=counts.size)


def resample_fixed(points: np.ndarray, samples: int) -> np.ndarray:
    """Resample strands of one vertex count to ``samples`` points uniform in arc length.

    Parameters
    ----------
    points : (S, n, 3) float, mm, root first; n >= 2.
    samples : number of output points per strand, >= 2.

    Returns
    -------
    (S, samples, 3) float32. Roots and tips are kept exactly; a strand of zero length
    collapses to copies of its root.
    """
    points = np.asarray(points)
    s, n = points.shape[:2]
    counts = np.full(s, n, dtype=np.int64)
    return resample_ragged(points.reshape(-1, 3), counts, samples)


def resample_ragged(points: np.ndarray, counts: np.ndarray, samples: int) -> np.ndarray:
    """Resample strands of any vertex counts (CSR layout) to ``samples`` points each.

    Parameters
    ----------
    points : (P, 3) float, mm; strand i is the next ``counts[i]`` points.
    counts : (S,) int, each >= 2.
    samples : output points per strand, >= 2.

    Returns
    -------
    (S, samples, 3) float32. Roots and tips are kept exactly.
    """
    return resample_with_values(points, counts, samples)[0]


def resample_with_values(
    points: np.ndarray, counts: np.ndarray, samples: int, values: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Like :func:`resample_ragged`, also interpolating per-vertex ``values`` (P, ...) at the
    same arc-length positions (e.g. widths). Returns ``(points (S, samples, 3) float32,
    values (S, samples, ...) float32 or None)``. Raises
    :class:`~hairgraph.limits.MemoryBudgetError` before allocating if the result cannot fit."""
    if samples < 2:
        raise ValueError(f"samples must be >= 2, got {samples}")
    counts = np.asarray(counts, dtype=np.int64)
    s = counts.size
    if s == 0:
        empty = np.zeros((0, samples, 3), dtype=np.float32)
        return empty, None if values is None else np.zeros((0, samples), np.float32)
    if counts.min() < 2:
        raise ValueError("every strand needs at least 2 points to be resampled")
    check_allocation(resample_bytes(s, int(counts.sum()), samples), "resampling",
                     detail=f"{s:,} strands × {samples:,} samples")
    from . import resample_kernels as rk

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    cum = rk.running_length(pts, starts, counts)  # (P,) running length over all strands
    idx = np.empty((s, samples), dtype=np.int64)
    t = np.empty((s, samples))
    rk.sample_positions(cum, starts, counts, np.linspace(0.0, 1.0, samples), idx, t)
    out = np.empty((s, samples, 3), dtype=np.float32)
    rk.lerp_points(np.ascontiguousarray(points, dtype=np.float32).reshape(-1, 3), idx, t, out)
    vals = None
    if values is not None:
        vals = _lerp(np.asarray(values, dtype=np.float64), idx, t)
    return out, None if vals is None else vals.astype(np.float32)


def _lerp(values: np.ndarray, idx: np.ndarray, t: np.ndarray) -> np.ndarray:
    """values[idx] + t * (values[idx + 1] - values[idx]), broadcasting trailing dims."""
    tt = t.reshape(t.shape + (1,) * (values.ndim - 1))
    return values[idx] + tt * (values[idx + 1] - values[idx])
