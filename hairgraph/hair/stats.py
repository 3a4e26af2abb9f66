"""Summary statistics of a set of strands (for reports and quick checks)."""

from __future__ import annotations

import numpy as np

from .resample import strand_lengths


def strand_statistics(points: np.ndarray, counts: np.ndarray) -> dict:
    """Counts, lengths and bounds of strands in CSR layout.

    Parameters
    ----------
    points : (P, 3) float, mm.
    counts : (S,) int, vertices per strand.

    Returns
    -------
    A JSON-ready dict: ``strands``, ``points``, ``points_per_strand`` (min, max),
    ``length_mm`` (mean, median, p5, p95, max), ``bounds_mm`` (min xyz, max xyz) and
    ``non_finite_points``.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    counts = np.asarray(counts, dtype=np.int64)
    out: dict = {"strands": int(counts.size), "points": int(points.shape[0]),
                 "non_finite_points": int((~np.isfinite(points).all(axis=1)).sum())}
    if counts.size == 0:
        return out
    lengths = strand_lengths(points, counts)
    finite = points[np.isfinite(points).all(axis=1)]
    out["points_per_strand"] = {"min": int(counts.min()), "max": int(counts.max())}
    out["length_mm"] = {
        "mean": float(lengths.mean()), "median": float(np.median(lengths)),
        "p5": float(np.percentile(lengths, 5)), "p95": float(np.percentile(lengths, 95)),
        "max": float(lengths.max()),
    }
    if finite.size:
        out["bounds_mm"] = {"min": finite.min(axis=0).round(3).tolist(),
                            "max": finite.max(axis=0).round(3).tolist()}
    return out
