"""Score one reconstruction against its ground truth (ALGORITHMS §10.2), as the benchmark does.

A result is rendered through the photo's camera with the renderer that made the photo
(:func:`hairgraph.hair.render_photo.render_hair_photo`, head occlusion included), so its mask,
orientation and depth are compared pixel for pixel with the ground truth's; its strands are
densified to 1 mm and compared in 3D with the target's.

The 3D point scores query a random subset of each point set (:data:`QUERY_POINTS`, seeded)
against the whole other set: the fractions of a precision or recall are estimated within
about ±0.5 % (binomial, 40,000 samples), where querying the ~4 M points of a long style
would cost seconds per variant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgraph.fidelity.metrics import (
    DepthPairs,
    densify_polylines,
    depth_orders,
    depth_pairs,
    occupancy,
    order_accuracy,
    orientation_error_deg,
    point_scores,
    point_tree,
    silhouette_iou,
)

#: Points of each set queried for the precision / recall / chamfer estimates.
QUERY_POINTS = 40000
#: Spacing of the densified strands, mm (ALGORITHMS §10.2).
DENSIFY_MM = 1.0
#: Depth pairs sampled in the ground-truth mask.
DEPTH_PAIRS = 10000
#: Supersampling of the scoring renders: the ground truth is defined at photo resolution, and
#: 1x gives the same masks, orientations and depths as the photo's 2x within 0.13 % of the
#: mask pixels and 0.013° (the demo's 10,000 strands), three times faster.
SCORE_SUPERSAMPLE = 1


@dataclass(frozen=True)
class Truth:
    """What every variant of one case is scored against.

    Attributes
    ----------
    mask, theta, depth : (H, W) the target rendered through the photo's camera (bool,
        radians in [0, π), mm).
    points : (P, 3) float64 mm, the target's strands densified to :data:`DENSIFY_MM`.
    pairs : the case's depth pairs (:func:`~hairgraph.fidelity.metrics.depth_pairs`).
    tree : :func:`~hairgraph.fidelity.metrics.point_tree` of ``points``, built once for
        every variant.
    occupied : (128³,) bool, :func:`~hairgraph.fidelity.metrics.occupancy` of ``points``,
        also built once.
    """

    mask: np.ndarray
    theta: np.ndarray
    depth: np.ndarray
    points: np.ndarray
    pairs: DepthPairs
    tree: object
    occupied: np.ndarray


def dense_points(strands) -> np.ndarray:
    """(P, 3) float64 mm: a :class:`~hairgraph.strands.Strands` densified to 1 mm."""
    return densify_polylines(strands.points, strands.counts, DENSIFY_MM)


def render_through(camera, strands, head: dict | None, seed: int = 0, supersample: int = 2):
    """``strands`` rendered through ``camera`` over ``head`` (``points``, ``faces``):
    a :class:`~hairgraph.hair.render_photo.RenderedPhoto`."""
    from hairgraph.hair.render_photo import render_hair_photo

    x, valid = strands.to_fixed()
    hv, hf = (None, None) if head is None else (head["points"], head["faces"])
    return render_hair_photo(camera, x, valid, hv, hf, seed=seed, supersample=supersample)


def truth_of(camera, strands, head: dict | None, seed: int = 0) -> Truth:
    """The :class:`Truth` of a held-out style's ``strands`` seen through ``camera``."""
    shot = render_through(camera, strands, head, seed, SCORE_SUPERSAMPLE)
    pairs = depth_pairs(shot.mask, shot.depth, count=DEPTH_PAIRS, seed=seed)
    points = dense_points(strands)
    return Truth(shot.mask, shot.theta, shot.depth, points, pairs, point_tree(points),
                 occupancy(points))


def score(truth: Truth, camera, strands, head: dict | None, seed: int = 0) -> dict:
    """Every §10.2 metric of one result against ``truth``: a JSON-ready dict with
    ``orientation_deg``, ``silhouette_iou``, ``depth_accuracy_pct`` and
    ``depth_coverage_pct``, ``occupancy_iou``, ``chamfer_mm`` and ``precision_pct`` /
    ``recall_pct`` / ``fscore_pct`` keyed by threshold (mm, as text)."""
    return score_with_orders(truth, camera, strands, head, seed)[0]


def score_with_orders(truth: Truth, camera, strands, head: dict | None,
                      seed: int = 0) -> tuple[dict, np.ndarray]:
    """:func:`score`'s dict and the result's :func:`~hairgraph.fidelity.metrics.depth_orders`
    (N,) int8 on ``truth.pairs``, so that results can be compared on the pairs they all
    cover."""
    shot = render_through(camera, strands, head, seed, SCORE_SUPERSAMPLE)
    orders = depth_orders(truth.pairs, shot.depth, shot.mask)
    accuracy, coverage = order_accuracy(orders)
    points = dense_points(strands)
    rng = np.random.default_rng(seed)
    scores = point_scores(points, truth.points, result_queries=_subset(points, rng),
                          target_queries=_subset(truth.points, rng), target_tree=truth.tree)
    return {
        "orientation_deg": orientation_error_deg(shot.theta, truth.theta, shot.mask,
                                                 truth.mask),
        "silhouette_iou": silhouette_iou(shot.mask, truth.mask),
        "depth_accuracy_pct": accuracy,
        "depth_coverage_pct": coverage,
        # occupancy_iou(points, truth.points), with the target's voxels built once
        "occupancy_iou": silhouette_iou(occupancy(points), truth.occupied),
        "chamfer_mm": scores["chamfer_mm"],
        **{f"{kind}_pct": {f"{t:g}": v for t, v in scores[kind].items()}
           for kind in ("precision", "recall", "fscore")},
    }, orders


def _subset(points: np.ndarray, rng) -> np.ndarray:
    if len(points) <= QUERY_POINTS:
        return points
    return points[rng.choice(len(points), QUERY_POINTS, replace=False)]
