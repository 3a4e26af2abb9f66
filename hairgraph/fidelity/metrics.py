"""Fidelity metrics of a reconstructed hairstyle against its ground truth (ALGORITHMS §10.2).

Pure functions of arrays, each tested on cases with known answers. Image arrays are indexed
``[v, u]`` (as :mod:`hairgraph.hair.render_photo` returns them); θ ∈ [0, π) in radians;
depths in mm along the camera's viewing direction (larger is farther); 3D points in mm, frame H.

- :func:`orientation_error_deg`: 2D orientation error inside both masks, HairSale-style
  (undirected, so at most 90°);
- :func:`silhouette_iou`: IoU of two masks;
- :func:`depth_pairs` and :func:`relative_depth_accuracy`: HairRida-style ordering accuracy of
  random pixel pairs (half local, half global) whose ground-truth depths differ by > 10 mm
  (:func:`depth_orders` and :func:`order_accuracy` for comparing results on the same pairs);
- :func:`occupancy_iou`: IoU of the voxels two point sets occupy on a fixed 128³ box;
- :func:`point_scores`: precision, recall and F-score at distance thresholds, and the chamfer
  distance, of two point sets (strands densified first with :func:`densify_polylines`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The fixed box of :func:`occupancy_iou`, mm, frame H: the standard head with room for
#: every catalogue style (waist-long hair included): 512 x 912 x 400 mm, so the 128³ voxels
#: are 4 x 7.1 x 3.1 mm.
OCCUPANCY_BOX_MM = ((-256.0, -656.0, -224.0), (256.0, 256.0, 176.0))
OCCUPANCY_RESOLUTION = 128
THRESHOLDS_MM = (2.0, 5.0, 10.0)


def orientation_error_deg(theta_a: np.ndarray, theta_b: np.ndarray, mask_a: np.ndarray,
                          mask_b: np.ndarray) -> float:
    """Mean undirected angle between two orientation maps inside ``mask_a & mask_b``, degrees.

    Parameters
    ----------
    theta_a, theta_b : (H, W) float, radians; orientations, so θ and θ + π are the same.
    mask_a, mask_b : (H, W) bool.

    Returns
    -------
    The mean of arccos |cos(θ_a − θ_b)| over the pixels in both masks, in [0°, 90°]; NaN
    when the masks do not overlap.
    """
    both = np.asarray(mask_a, bool) & np.asarray(mask_b, bool)
    if not both.any():
        return float("nan")
    cos = np.abs(np.cos(np.asarray(theta_a, np.float64)[both]
                        - np.asarray(theta_b, np.float64)[both]))
    return float(np.degrees(np.arccos(np.clip(cos, 0.0, 1.0))).mean())


def silhouette_iou(mask_a: np.ndarray, mask_b: np.ndarray) -> float:
    """|a ∩ b| / |a ∪ b| of two (H, W) bool masks (1 for two empty masks)."""
    a, b = np.asarray(mask_a, bool), np.asarray(mask_b, bool)
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else float(np.count_nonzero(a & b) / union)


@dataclass(frozen=True)
class DepthPairs:
    """Pixel pairs for :func:`relative_depth_accuracy`.

    Attributes
    ----------
    first, second : (M, 2) int, pixels as (v, u) rows, inside the ground-truth mask.
    farther : (M,) bool, the second pixel is farther than the first in the ground truth.
    """

    first: np.ndarray
    second: np.ndarray
    farther: np.ndarray

    def __len__(self) -> int:
        return int(self.farther.size)


def depth_pairs(mask: np.ndarray, depth: np.ndarray, count: int = 10000,
                local_px: float = 30.0, min_gap_mm: float = 10.0, seed: int = 0,
                max_rounds: int = 20) -> DepthPairs:
    """Random pixel pairs inside ``mask`` whose ``depth`` differs by more than ``min_gap_mm``.

    Half the pairs are local (the second pixel within ``local_px`` of the first, uniform in
    the square), half global (both uniform over the mask). Candidates are drawn in rounds
    until ``count`` pairs pass (or ``max_rounds`` rounds ran: a flat or tiny mask gives
    fewer). Seeded: the same inputs give the same pairs.

    Parameters
    ----------
    mask : (H, W) bool, the ground-truth hair mask.
    depth : (H, W) float, mm, the ground-truth depth (read on ``mask``).
    """
    mask = np.asarray(mask, bool)
    depth = np.asarray(depth, np.float64)
    pixels = np.argwhere(mask)
    rng = np.random.default_rng(seed)
    kept: list[tuple[np.ndarray, np.ndarray]] = []
    total = 0
    for _ in range(max_rounds if len(pixels) else 0):
        first, second = _candidates(pixels, mask, count, local_px, rng)
        gap = depth[second[:, 0], second[:, 1]] - depth[first[:, 0], first[:, 1]]
        good = np.abs(gap) > min_gap_mm
        kept.append((first[good], second[good]))
        total += int(good.sum())
        if total >= count:
            break
    if not kept:
        empty = np.zeros((0, 2), np.int64)
        return DepthPairs(empty, empty, np.zeros(0, bool))
    first = np.concatenate([k[0] for k in kept])[:count]
    second = np.concatenate([k[1] for k in kept])[:count]
    farther = depth[second[:, 0], second[:, 1]] > depth[first[:, 0], first[:, 1]]
    return DepthPairs(first, second, farther)


def _candidates(pixels: np.ndarray, mask: np.ndarray, count: int, local_px: float, rng):
    """(first, second) (2·count', 2) candidate pairs: local ones (second within the square of
    half-side ``local_px`` around the first, kept when inside ``mask``) and global ones."""
    n_local = count - count // 2
    first_local = pixels[rng.integers(0, len(pixels), n_local)]
    offset = rng.integers(-int(local_px), int(local_px) + 1, size=(n_local, 2))
    second_local = first_local + offset
    h, w = mask.shape
    inside = ((second_local >= 0) & (second_local < (h, w))).all(axis=1)
    first_local, second_local = first_local[inside], second_local[inside]
    in_mask = mask[second_local[:, 0], second_local[:, 1]]
    first_local, second_local = first_local[in_mask], second_local[in_mask]
    n_global = count // 2
    first_global = pixels[rng.integers(0, len(pixels), n_global)]
    second_global = pixels[rng.integers(0, len(pixels), n_global)]
    # interleave local and global, so a prefix of the pairs keeps their mix
    return (_interleave(first_local, first_global), _interleave(second_local, second_global))


def _interleave(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n = min(len(a), len(b))
    both = np.empty((2 * n, 2), np.int64)
    both[0::2], both[1::2] = a[:n], b[:n]
    return np.concatenate([both, a[n:], b[n:]])


def depth_orders(pairs: DepthPairs, depth: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(N,) int8, one per pair of ``pairs``: 1 when the result covers both pixels and orders
    their depths as the ground truth does, 0 when it covers both and does not (a tie counts
    as wrong), -1 when it misses either pixel.

    Parameters
    ----------
    pairs : from :func:`depth_pairs` on the ground truth.
    depth : (H, W) float, mm, the result's depth.
    covered : (H, W) bool, pixels the result covers.
    """
    a, b = pairs.first, pairs.second
    covered = np.asarray(covered, bool)
    both = covered[a[:, 0], a[:, 1]] & covered[b[:, 0], b[:, 1]]
    depth = np.asarray(depth, np.float64)
    da, db = depth[a[:, 0], a[:, 1]], depth[b[:, 0], b[:, 1]]
    right = np.where(pairs.farther, db > da, db < da)
    return np.where(both, right.astype(np.int8), np.int8(-1))


def order_accuracy(orders: np.ndarray, among: np.ndarray | None = None) -> tuple[float, float]:
    """(accuracy %, coverage %) of :func:`depth_orders`' ``orders`` (N,), over the pairs
    ``among`` (N,) bool (default all): accuracy over the covered ones (NaN when none is)."""
    orders = np.asarray(orders)
    if among is not None:
        orders = orders[np.asarray(among, bool)]
    if orders.size == 0:
        return float("nan"), 0.0
    covered = orders >= 0
    coverage = 100.0 * float(covered.mean())
    if not covered.any():
        return float("nan"), coverage
    return 100.0 * float((orders[covered] == 1).mean()), coverage


def relative_depth_accuracy(pairs: DepthPairs, depth: np.ndarray,
                            covered: np.ndarray) -> tuple[float, float]:
    """(accuracy %, coverage %) of a result's depth on ground-truth ``pairs``.

    Parameters
    ----------
    pairs : from :func:`depth_pairs` on the ground truth.
    depth : (H, W) float, mm, the result's depth.
    covered : (H, W) bool, pixels the result covers.

    Returns
    -------
    accuracy : % of the pairs with both pixels covered whose result depths are ordered as
        the ground truth's (a tie counts as wrong); NaN when no pair is covered.
    coverage : % of the pairs with both pixels covered.
    """
    if len(pairs) == 0:
        return float("nan"), 0.0
    return order_accuracy(depth_orders(pairs, depth, covered))


def occupancy(points: np.ndarray, box=OCCUPANCY_BOX_MM,
              resolution: int = OCCUPANCY_RESOLUTION) -> np.ndarray:
    """(resolution³,) bool: the voxels of ``box`` (lo, hi in mm) holding any of ``points``
    (N, 3) mm, flattened in C order; points outside the box are left out. Densify strands
    finer than a voxel first (:func:`densify_polylines`) so that none skips a voxel."""
    lo, hi = (np.asarray(b, np.float64) for b in box)
    p = np.asarray(points, np.float64).reshape(-1, 3)
    cell = np.floor((p - lo) / (hi - lo) * resolution).astype(np.int64)
    inside = ((cell >= 0) & (cell < resolution)).all(axis=1)
    flat = np.ravel_multi_index(cell[inside].T, (resolution,) * 3)
    out = np.zeros(resolution**3, bool)
    out[flat] = True
    return out


def occupancy_iou(points_a: np.ndarray, points_b: np.ndarray, box=OCCUPANCY_BOX_MM,
                  resolution: int = OCCUPANCY_RESOLUTION) -> float:
    """IoU of the voxels :func:`occupancy` marks for two point sets (N, 3) and (M, 3), mm."""
    return silhouette_iou(occupancy(points_a, box, resolution),
                          occupancy(points_b, box, resolution))


def densify_polylines(points: np.ndarray, counts: np.ndarray,
                      spacing_mm: float = 1.0) -> np.ndarray:
    """(M, 3) float64 points along polylines, at most ``spacing_mm`` apart along each.

    Every segment of length L is cut into ceil(L / spacing) equal steps; each strand keeps
    its vertices. ``points`` (P, 3) mm in CSR layout with ``counts`` (S,) vertices a strand.
    """
    p = np.asarray(points, np.float64).reshape(-1, 3)
    counts = np.asarray(counts, np.int64)
    if p.shape[0] == 0:
        return p
    owner = np.repeat(np.arange(counts.size), counts)
    starts = np.flatnonzero(owner[:-1] == owner[1:])  # segment i runs from p[i] to p[i+1]
    seg = p[starts + 1] - p[starts]
    steps = np.maximum(1, np.ceil(np.linalg.norm(seg, axis=1) / spacing_mm)).astype(np.int64)
    which = np.repeat(np.arange(starts.size), steps)
    first = np.cumsum(steps) - steps
    t = (np.arange(which.size) - first[which]) / steps[which]
    inner = p[starts[which]] + t[:, None] * seg[which]
    ends = np.r_[np.cumsum(counts) - 1][counts > 0]
    return np.concatenate([inner, p[ends]])


def point_scores(result: np.ndarray, target: np.ndarray, thresholds_mm=THRESHOLDS_MM,
                 result_queries: np.ndarray | None = None,
                 target_queries: np.ndarray | None = None, target_tree=None) -> dict:
    """Precision, recall and F-score at each threshold, and the chamfer distance (mm).

    Parameters
    ----------
    result, target : (N, 3) and (M, 3) float, mm (strands densified, e.g. to 1 mm).
    thresholds_mm : distances t: a result point counts toward precision when a target point
        lies within t of it, a target point toward recall when a result point does.
    result_queries, target_queries : the points whose distances are averaged (default all of
        ``result`` / ``target``): a random subset estimates the same fractions for less,
        each still measured against the whole other set.
    target_tree : a ``cKDTree`` of ``target`` when the caller has one (scoring several
        results against one target).

    Returns
    -------
    ``{"chamfer_mm": ½(mean_result d(·, target) + mean_target d(·, result)),
    "precision": {t: %}, "recall": {t: %}, "fscore": {t: %}}`` with the thresholds as keys
    (F = 2PR / (P + R), 0 when both are 0).
    """
    result = np.asarray(result, np.float64).reshape(-1, 3)
    target = np.asarray(target, np.float64).reshape(-1, 3)
    if len(result) == 0 or len(target) == 0:
        raise ValueError("point_scores: both point sets must be non-empty")
    rq = result if result_queries is None else np.asarray(result_queries, np.float64)
    tq = target if target_queries is None else np.asarray(target_queries, np.float64)
    tree = point_tree(target) if target_tree is None else target_tree
    to_target = tree.query(rq.reshape(-1, 3), workers=-1)[0]
    to_result = point_tree(result).query(tq.reshape(-1, 3), workers=-1)[0]
    out: dict = {"chamfer_mm": 0.5 * float(to_target.mean() + to_result.mean()),
                 "precision": {}, "recall": {}, "fscore": {}}
    for t in thresholds_mm:
        p = 100.0 * float((to_target <= t).mean())
        r = 100.0 * float((to_result <= t).mean())
        out["precision"][t], out["recall"][t] = p, r
        out["fscore"][t] = 0.0 if p + r == 0 else 2 * p * r / (p + r)
    return out


def point_tree(points: np.ndarray):
    """A ``cKDTree`` of (N, 3) points for exact nearest-neighbour queries. Sliding-midpoint
    splits (``balanced_tree=False``) suit points strung along strands: on 1.3 M densified
    points it builds 5x and answers 40,000 queries 10x faster than the balanced default."""
    from scipy.spatial import cKDTree

    return cKDTree(points, balanced_tree=False, compact_nodes=False)
