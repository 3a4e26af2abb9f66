"""k-means clustering of feature vectors (scipy.cluster.vq.kmeans2), seeded.

Used to group roots into clumps (a clump never straddles a part when the comb direction is
one of the features) and, later, strands into guides.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.cluster.vq import kmeans2, vq

__all__ = ["kmeans"]


def kmeans(features: np.ndarray, k: int, rng: np.random.Generator, iterations: int = 10,
           assign: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Cluster ``features`` into ``k`` groups.

    Parameters
    ----------
    features : (N, D) float, N >= 1; units are the caller's (weight the columns to taste).
    k : number of clusters, clipped to [1, N].
    rng : the seed (the initial centres are ``k`` distinct feature rows drawn from it).
    iterations : Lloyd iterations.
    assign : (M, D) float, optional points to label with the final centres (default: the
        features themselves).

    Returns
    -------
    centres : (k, D) float64.  labels : (N,) or (M,) int64, the nearest centre of each point.
    A cluster left empty keeps its initial centre.
    """
    x = np.asarray(features, dtype=np.float64)
    if x.ndim != 2 or x.shape[0] == 0:
        raise ValueError(f"kmeans: features must be (N, D) with N >= 1, got {x.shape}")
    k = int(min(max(k, 1), x.shape[0]))
    init = x[rng.choice(x.shape[0], k, replace=False)]
    with warnings.catch_warnings():  # an empty cluster keeps its centre; no need to warn
        warnings.simplefilter("ignore")
        centres, _ = kmeans2(x, init, iter=iterations, minit="matrix", missing="warn")
    pts = x if assign is None else np.asarray(assign, dtype=np.float64)
    labels, _ = vq(pts, centres, check_finite=False)
    return centres, labels.astype(np.int64)
