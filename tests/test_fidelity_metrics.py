"""Fidelity metrics on cases with known answers (ALGORITHMS §10.2)."""

import math

import numpy as np
import pytest

from hairgraph.fidelity.metrics import (
    OCCUPANCY_BOX_MM,
    densify_polylines,
    depth_orders,
    depth_pairs,
    occupancy_iou,
    order_accuracy,
    orientation_error_deg,
    point_scores,
    relative_depth_accuracy,
    silhouette_iou,
)

H, W = 120, 160


def _theta(seed=0):
    return np.random.default_rng(seed).uniform(0, np.pi, (H, W))


def test_orientation_error_of_identical_maps_is_zero_and_ignores_direction():
    theta, mask = _theta(), np.ones((H, W), bool)
    assert orientation_error_deg(theta, theta, mask, mask) == pytest.approx(0.0, abs=1e-6)
    assert orientation_error_deg(theta, theta + np.pi, mask, mask) == pytest.approx(0.0,
                                                                                   abs=1e-5)


def test_orientation_error_of_a_known_rotation():
    theta, mask = _theta(), np.ones((H, W), bool)
    assert orientation_error_deg(theta, theta + np.radians(30), mask, mask) == pytest.approx(30)
    # 100 degrees apart is 80 degrees between the undirected lines: capped at 90
    assert orientation_error_deg(theta, theta + np.radians(100), mask, mask) == pytest.approx(80)


def test_orientation_error_counts_only_the_masks_intersection():
    theta, other = _theta(), _theta() + np.radians(45)
    a = np.zeros((H, W), bool)
    b = np.zeros((H, W), bool)
    a[:, :100], b[:, 60:] = True, True
    other[:, :60] = theta[:, :60]  # equal where only a is set: must not count
    assert orientation_error_deg(theta, other, a, b) == pytest.approx(45)
    b[:] = False
    b[:, 120:] = True
    assert math.isnan(orientation_error_deg(theta, other, a, b))


def test_silhouette_iou_of_shifted_squares():
    a = np.zeros((40, 40), bool)
    b = np.zeros((40, 40), bool)
    a[10:20, 10:20], b[10:20, 15:25] = True, True
    assert silhouette_iou(a, a) == 1.0
    assert silhouette_iou(a, b) == pytest.approx(50 / 150)
    assert silhouette_iou(a, np.zeros_like(a)) == 0.0


def _ramp():
    """Depth growing 1 mm per pixel to the right, inside a rectangle mask."""
    depth = np.tile(np.arange(W, dtype=np.float64), (H, 1))
    mask = np.zeros((H, W), bool)
    mask[10:110, 5:155] = True
    return mask, depth


def test_depth_pairs_are_inside_the_mask_far_enough_apart_and_half_local():
    mask, depth = _ramp()
    pairs = depth_pairs(mask, depth, count=10000, seed=1)
    assert len(pairs) == 10000
    for side in (pairs.first, pairs.second):
        assert mask[side[:, 0], side[:, 1]].all()
    gap = depth[pairs.second[:, 0], pairs.second[:, 1]] - depth[pairs.first[:, 0],
                                                               pairs.first[:, 1]]
    assert (np.abs(gap) > 10).all()
    np.testing.assert_array_equal(pairs.farther, gap > 0)
    near = np.abs(pairs.second - pairs.first).max(axis=1) <= 30
    assert 0.35 < near.mean() < 0.75  # the global half is mostly far apart on this mask
    again = depth_pairs(mask, depth, count=10000, seed=1)
    np.testing.assert_array_equal(again.first, pairs.first)


def test_relative_depth_accuracy_of_the_truth_its_reverse_and_partial_coverage():
    mask, depth = _ramp()
    pairs = depth_pairs(mask, depth, count=4000, seed=2)
    assert relative_depth_accuracy(pairs, depth, mask) == (100.0, 100.0)
    assert relative_depth_accuracy(pairs, -depth, mask) == (0.0, 100.0)
    assert relative_depth_accuracy(pairs, depth * 0, mask)[0] == 0.0  # ties are wrong
    left = np.zeros_like(mask)
    left[:, :80] = True
    both = left[pairs.first[:, 0], pairs.first[:, 1]] & left[pairs.second[:, 0],
                                                             pairs.second[:, 1]]
    accuracy, coverage = relative_depth_accuracy(pairs, depth + 3.0, left)
    assert accuracy == 100.0 and coverage == pytest.approx(100 * both.mean())


def test_depth_orders_compare_two_results_on_the_pairs_both_cover():
    mask, depth = _ramp()
    pairs = depth_pairs(mask, depth, count=4000, seed=3)
    left = np.zeros_like(mask)
    left[:, :80] = True
    wide = depth_orders(pairs, depth, mask)  # covers every pair, right on each
    narrow = depth_orders(pairs, -depth, left)  # covers the left part only, wrong on it
    assert set(np.unique(wide)) == {1} and set(np.unique(narrow)) == {-1, 0}
    common = (wide >= 0) & (narrow >= 0)
    assert order_accuracy(wide, common) == (100.0, 100.0)
    assert order_accuracy(narrow, common) == (0.0, 100.0)
    accuracy, coverage = order_accuracy(narrow)
    assert accuracy == 0.0 and coverage == pytest.approx(100 * common.mean())
    assert math.isnan(order_accuracy(narrow, np.zeros(len(pairs), bool))[0])


def test_depth_pairs_of_a_flat_mask_are_none():
    mask = np.ones((H, W), bool)
    pairs = depth_pairs(mask, np.zeros((H, W)), count=100, max_rounds=3)
    assert len(pairs) == 0
    assert math.isnan(relative_depth_accuracy(pairs, np.zeros((H, W)), mask)[0])


def _voxel_block(shift_voxels: int = 0) -> np.ndarray:
    """Points at the centres of a 10 x 10 x 10 block of the occupancy grid's voxels."""
    lo, hi = (np.asarray(b) for b in OCCUPANCY_BOX_MM)
    size = (hi - lo) / 128
    idx = np.stack(np.meshgrid(*[np.arange(60, 70)] * 3, indexing="ij"), -1).reshape(-1, 3)
    idx = idx + [shift_voxels, 0, 0]
    return lo + (idx + 0.5) * size


def test_occupancy_iou_of_a_block_and_its_one_voxel_shift():
    block = _voxel_block()
    assert occupancy_iou(block, block) == 1.0
    assert occupancy_iou(block, _voxel_block(1)) == pytest.approx(900 / 1100)
    assert occupancy_iou(block, block + [0.0, 0.0, 5000.0]) == 0.0  # outside the box


def test_densify_keeps_vertices_and_does_not_bridge_strands():
    pts = np.array([[0, 0, 0], [10, 0, 0], [10, 0, 0.5], [100, 0, 0], [100, 5, 0]], float)
    dense = densify_polylines(pts, np.array([3, 2]), spacing_mm=1.0)
    x = dense[dense[:, 0] < 50]
    assert len(x) == 12  # 10 steps, 1 step, the end vertex
    assert not ((dense[:, 0] > 11) & (dense[:, 0] < 99)).any()
    gaps = np.linalg.norm(np.diff(x[:11], axis=0), axis=1)
    np.testing.assert_allclose(gaps, 1.0)
    assert len(dense[dense[:, 0] > 50]) == 6


def _strands(shift=(0.0, 0.0, 0.0)):
    """20 straight strands 200 mm long, 50 mm apart, as densified points."""
    t = np.linspace(0, 200, 101)
    pts = np.concatenate([np.stack([np.full_like(t, 50.0 * k), -t, np.zeros_like(t)], 1)
                          for k in range(20)])
    return densify_polylines(pts + shift, np.full(20, 101), 1.0)


def test_point_scores_of_identical_and_shifted_strands():
    same = point_scores(_strands(), _strands())
    assert same["chamfer_mm"] == 0.0
    assert all(same["fscore"][t] == 100.0 for t in (2.0, 5.0, 10.0))
    shifted = point_scores(_strands((3.0, 0.0, 0.0)), _strands())
    assert shifted["chamfer_mm"] == pytest.approx(3.0)
    assert shifted["fscore"][2.0] == 0.0
    assert shifted["fscore"][5.0] == 100.0 and shifted["fscore"][10.0] == 100.0


def test_point_scores_precision_and_recall_of_a_partial_result():
    target = _strands()
    half = target[target[:, 0] < 475]  # the first 10 strands
    s = point_scores(half, target)
    assert s["precision"][2.0] == 100.0
    assert s["recall"][2.0] == pytest.approx(50.0, abs=0.5)
    assert s["fscore"][2.0] == pytest.approx(200 * 0.5 / 1.5, abs=0.5)
    with pytest.raises(ValueError, match="non-empty"):
        point_scores(np.zeros((0, 3)), target)


def test_the_held_out_split_is_in_the_catalogue_and_disjoint_from_the_database():
    from hairgraph.fidelity.split import HELD_OUT, database_styles, held_out_names
    from hairgraph.hair.styles import CATALOGUE

    held = held_out_names()
    assert len(held) >= 10 and set(held) <= set(CATALOGUE)
    assert not set(held) & set(database_styles())
    assert set(held) | set(database_styles()) == set(CATALOGUE)
    kinds = " ".join(HELD_OUT.values())
    for kind in ("short", "medium", "long", "curly", "fringe", "ponytail", "bun"):
        assert kind in kinds


def test_point_scores_with_a_prebuilt_target_tree_are_the_same():
    from scipy.spatial import cKDTree

    result, target = _strands((3.0, 1.0, 0.0)), _strands()
    # the balanced default tree gives the same exact nearest neighbours
    assert point_scores(result, target, target_tree=cKDTree(target)) == point_scores(result,
                                                                                    target)
