"""Aligning a foreign hairstyle to the standard head (ALGORITHMS §1.1).

Explicit alignment is a similarity ``x -> s R x + t`` from params; the automatic option fits
the example's root region onto the standard scalp by trimmed similarity ICP (Umeyama's
closed form per iteration) from each example root to its nearest scalp point.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation


def euler_xyz(degrees: np.ndarray) -> np.ndarray:
    """(3, 3) rotation ``Rz @ Ry @ Rx`` for angles (x, y, z) in degrees (x applied first)."""
    # Extrinsic x, then y, then z: the matrix Rz @ Ry @ Rx.
    angles = np.asarray(degrees, dtype=np.float64)
    return Rotation.from_euler("xyz", angles, degrees=True).as_matrix()


Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
"""Rotation taking a Z-up frame (x right, y forward... z up) to hairgraph's Y-up frame H."""


def umeyama(src: np.ndarray, dst: np.ndarray, scale: bool = True,
            rotation: bool = True) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity ``dst ≈ s R src + t`` (Umeyama 1991).

    Parameters
    ----------
    src, dst : (N, 3) float, corresponding points.
    scale : fit s (else s = 1); rotation : fit R (else R = I).

    Returns
    -------
    (s, R (3, 3), t (3,)).
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - mu_s, dst - mu_d
    var_s = float((a * a).sum() / len(a))
    if rotation:
        cov = b.T @ a / len(a)
        u, sig, vt = np.linalg.svd(cov)
        d = np.eye(3)
        if np.linalg.det(u) * np.linalg.det(vt) < 0:
            d[2, 2] = -1.0
        r = u @ d @ vt
        s = float(np.trace(np.diag(sig) @ d) / var_s) if scale and var_s > 0 else 1.0
    else:
        r = np.eye(3)
        s = float((a * b).sum() / len(a) / var_s) if scale and var_s > 0 else 1.0
    t = mu_d - s * r @ mu_s
    return s, r, t


def fit_roots_to_scalp(roots: np.ndarray, scalp: np.ndarray, iterations: int = 200,
                       trim: float = 0.9, rotation: bool = True, scale: bool = True,
                       init: tuple[float, np.ndarray, np.ndarray] | None = None):
    """Similarity that puts an example's roots on the standard scalp.

    Parameters
    ----------
    roots : (N, 3) float, the example's root points (first point of each strand), any units.
    scalp : (M, 3) float, mm, dense points on the standard scalp (e.g. the standard roots).
    iterations : at most this many ICP iterations (stops when the RMS settles).
    trim : fraction of closest pairs used per iteration.
    rotation : also fit a rotation.
    scale : also fit the scale (only well posed when the roots cover most of the scalp:
        one-sided closest points let a partial groom shrink toward a point).
    init : starting (s, R, t); default: scale matching the RMS spread of both point sets
        and their centroids aligned.

    Returns
    -------
    (s, R (3, 3), t (3,), rms_mm): ``s R x + t`` maps example coordinates to frame H mm;
    ``rms_mm`` is the RMS distance of the kept roots to the scalp after the fit.
    """
    roots = np.asarray(roots, dtype=np.float64)
    scalp = np.asarray(scalp, dtype=np.float64)
    tree = cKDTree(scalp)
    if init is None:
        spread_r = np.sqrt(((roots - roots.mean(0)) ** 2).sum(1).mean())
        spread_s = np.sqrt(((scalp - scalp.mean(0)) ** 2).sum(1).mean())
        s = spread_s / spread_r if spread_r > 0 else 1.0
        r = np.eye(3)
        t = scalp.mean(0) - s * roots.mean(0)
    else:
        s, r, t = init
    keep = max(3, int(trim * len(roots)))
    rms = np.inf
    for _ in range(iterations):
        moved = s * roots @ r.T + t
        dist, idx = tree.query(moved)
        order = np.argsort(dist)[:keep]
        s_fit, r, t = umeyama(roots[order], scalp[idx[order]], scale=scale, rotation=rotation)
        if scale:
            s = s_fit
        else:  # keep the given scale: refit the translation for it
            t = (scalp[idx[order]] - s * roots[order] @ r.T).mean(axis=0)
        new_rms = float(np.sqrt(np.mean(dist[order] ** 2)))
        if abs(rms - new_rms) < 1e-7:
            break
        rms = new_rms
    moved = s * roots @ r.T + t
    dist, _ = tree.query(moved)
    return s, r, t, float(np.sqrt(np.mean(np.sort(dist)[:keep] ** 2)))
