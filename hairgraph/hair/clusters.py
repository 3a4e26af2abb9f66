"""Strand clusters for the final strand shapes (ALGORITHMS §9.1; paper §5.3).

The strands are grouped into k = 300 clusters by k-means on root positions and strand shapes
"as in Wang et al. 2009". Each strand is described by (§9.1 [default])

    f(S) = [w_r x_0 ; w_s (x(t_k) - x_0)_{k=1..10}]  in R^33,

its root and its root-aligned points at normalised arc lengths t_k = k / 10, with each block
scaled to unit total variance (over the valid strands) so that position and shape count the
same; optionally ``w_L * length`` is appended. k-means is scipy's ``kmeans2`` (Lloyd) from
k-means++ seeds (Arthur & Vassilvitskii 2007; random rows instead leave well-separated groups
merged or split most of the time) drawn from a seeded generator, so the result is
deterministic; the seeding keeps one running distance per strand (scipy's own ``minit='++'``
recomputes all distances for every new seed: 10 s at 10,000 strands x 300). A cluster
left empty is re-seeded with the member farthest from its centre in the largest cluster
(§9.1). Each cluster's *centre strand* is a real member -- the one nearest to the cluster's
mean in feature space -- because Stages 7-8 need a real projected curve.

10,000 strands x 100 samples into 300 clusters take about 0.3 s (``benchmarks/helix_fit.py``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.cluster.vq import kmeans2, vq

from hairgraph.hair.resample import resample_fixed

__all__ = ["StrandClusters", "cluster_strands", "strand_features"]

#: Shape samples of the feature vector: x(t_k) at t_k = k / SHAPE_SAMPLES, k = 1..SHAPE_SAMPLES.
SHAPE_SAMPLES = 10


@dataclass(frozen=True)
class StrandClusters:
    """Clusters of strands.

    Attributes
    ----------
    labels : (N,) int64, the cluster of each strand in ``0 .. count - 1``; -1 for an invalid
        strand.
    centre : (count,) int64, the index (into the N strands) of each cluster's centre strand,
        a member of it.
    """

    labels: np.ndarray
    centre: np.ndarray

    @property
    def count(self) -> int:
        """Number of clusters (every one has at least one member)."""
        return len(self.centre)

    def members(self, cluster: int) -> np.ndarray:
        """Indices of the strands of one cluster."""
        return np.flatnonzero(self.labels == cluster)


def strand_features(points: np.ndarray, valid: np.ndarray | None = None,
                    length_weight: float = 0.0) -> np.ndarray:
    """The §9.1 feature vectors of strands.

    Parameters
    ----------
    points : (N, n, 3) float, mm, root first, n >= 2.
    valid : (N,) bool, the strands whose spread sets the block weights (default: all).
    length_weight : weight of the strand length (in units of its standard deviation)
        appended as a 34th feature; 0 leaves it out.

    Returns
    -------
    (N, 33) or (N, 34) float64: ``[w_r x_0, w_s (x(t_k) - x_0)]``, each block of unit total
    variance over the valid strands; NaN rows for strands that are not finite.
    """
    pts = np.asarray(points, dtype=np.float64)
    finite = np.all(np.isfinite(pts), axis=(1, 2))
    ok = finite if valid is None else finite & np.asarray(valid, dtype=bool)
    at = np.full((len(pts), SHAPE_SAMPLES + 1, 3), np.nan)
    # Only finite strands: one NaN strand would spoil the strands after it in a batch.
    at[finite] = resample_fixed(pts[finite], SHAPE_SAMPLES + 1)  # t = 0, 0.1, .., 1
    root = at[:, 0]
    shape = (at[:, 1:] - root[:, None]).reshape(len(pts), -1)
    blocks = [root, shape]
    if length_weight > 0:
        seg = np.linalg.norm(np.diff(pts, axis=1), axis=2).sum(axis=1)
        blocks.append(length_weight * seg[:, None])
    out = []
    for b in blocks:
        spread = np.sqrt(np.sum(np.var(b[ok], axis=0))) if ok.any() else 0.0
        out.append(b / spread if spread > 1e-12 else b * 0.0)
    return np.hstack(out)


def _plus_plus(x: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k-means++ seeds (k, D): the first row uniformly, each next one with probability
    proportional to its squared distance to the nearest seed so far."""
    seeds = np.empty((k, x.shape[1]))
    seeds[0] = x[rng.integers(len(x))]
    d2 = np.sum((x - seeds[0]) ** 2, axis=1)
    for i in range(1, k):
        total = d2.sum()
        j = rng.choice(len(x), p=d2 / total) if total > 0 else rng.integers(len(x))
        seeds[i] = x[j]
        np.minimum(d2, np.sum((x - seeds[i]) ** 2, axis=1), out=d2)
    return seeds


def _fill_empty(x: np.ndarray, centres: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Re-seed empty clusters (§9.1): each takes the member farthest from its centre in the
    largest cluster, then everything is re-assigned. Returns the labels; clusters that stay
    empty (fewer distinct strands than clusters) are left so and dropped by the caller."""
    for _ in range(len(centres)):
        sizes = np.bincount(labels, minlength=len(centres))
        empty = np.flatnonzero(sizes == 0)
        if empty.size == 0:
            break
        big = int(np.argmax(sizes))
        members = np.flatnonzero(labels == big)
        d = np.sum((x[members] - centres[big]) ** 2, axis=1)
        if d.max() <= 0.0:  # the largest cluster is one repeated strand: nothing to split off
            break
        centres[empty[0]] = x[members[np.argmax(d)]]
        labels, _ = vq(x, centres, check_finite=False)
    return labels


def cluster_strands(points: np.ndarray, k: int = 300, valid: np.ndarray | None = None,
                    seed: int = 0, iterations: int = 10,
                    length_weight: float = 0.0) -> StrandClusters:
    """k-means of strands on root positions and shapes (§9.1), with real centre strands.

    Parameters
    ----------
    points : (N, n, 3) float, mm, frame H, root first, n >= 2.
    k : clusters (the paper's 300); at most the number of valid strands.
    valid : (N,) bool; invalid strands get label -1 and are never a centre.
    seed : seeds the k-means++ draw (same seed, same clusters).
    iterations : Lloyd iterations.
    length_weight : see :func:`strand_features`.

    Returns
    -------
    StrandClusters with ``count = min(k, valid strands)`` non-empty clusters (fewer only when
    strands repeat exactly), numbered by their centre strand's index.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 3 or pts.shape[1] < 2 or pts.shape[2] != 3:
        raise ValueError(f"cluster_strands: points must be (N, n >= 2, 3), got {pts.shape}")
    ok = np.all(np.isfinite(pts), axis=(1, 2))
    if valid is not None:
        ok = ok & np.asarray(valid, dtype=bool)
    idx = np.flatnonzero(ok)
    labels = np.full(len(pts), -1, dtype=np.int64)
    if idx.size == 0 or k < 1:
        return StrandClusters(labels=labels, centre=np.zeros(0, dtype=np.int64))
    x = strand_features(pts, ok, length_weight)[idx]
    k = int(min(k, idx.size))
    with warnings.catch_warnings():  # an empty cluster is re-seeded below; no need to warn
        warnings.simplefilter("ignore")
        centres, lab = kmeans2(x, _plus_plus(x, k, np.random.default_rng(seed)),
                               iter=iterations, minit="matrix", missing="warn")
    lab = _fill_empty(x, centres, lab)
    return _with_centres(x, idx, lab, labels)


def _with_centres(x: np.ndarray, idx: np.ndarray, lab: np.ndarray,
                  labels: np.ndarray) -> StrandClusters:
    """Centre strand of every non-empty cluster (the member nearest to the members' mean)
    and labels renumbered in the order of the centres' indices."""
    used = np.unique(lab)
    mean = np.zeros((lab.max() + 1, x.shape[1]))
    np.add.at(mean, lab, x)
    mean /= np.maximum(np.bincount(lab, minlength=len(mean)), 1)[:, None]
    d = np.sum((x - mean[lab]) ** 2, axis=1)
    order = np.lexsort((d, lab))  # by cluster, nearest first
    first = order[np.searchsorted(lab[order], used)]
    centre = idx[first]
    rank = np.argsort(np.argsort(centre))  # clusters numbered by their centre's index
    new = np.full(lab.max() + 1, -1, dtype=np.int64)
    new[used] = rank
    labels[idx] = new[lab]
    return StrandClusters(labels=labels, centre=np.sort(centre))
