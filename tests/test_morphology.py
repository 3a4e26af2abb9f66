"""Ball morphology (hairgraph.hair.morphology) against scipy's exact distance transform."""

import numpy as np
import pytest
from scipy import ndimage

from hairgraph.hair.morphology import ball, dilate_ball, erode_ball, fill_holes

RADII = (1.0, 1.5, 2.0, 2.5, 3.0)


def _masks(seed):
    rng = np.random.default_rng(seed)
    sparse = rng.random((17, 13, 15)) > 0.96
    sparse[0, 0, 0] = sparse[-1, -1, -1] = True  # the box reaches the volume's faces
    blob = ndimage.gaussian_filter(rng.random((19, 16, 14)), 2.0) > 0.5
    return sparse, blob


@pytest.mark.parametrize("radius", RADII)
def test_dilate_ball_is_the_distance_threshold_and_binary_dilation(radius):
    for mask in _masks(int(radius * 2)):
        got = dilate_ball(mask, radius)
        np.testing.assert_array_equal(got, ndimage.distance_transform_edt(~mask) <= radius)
        np.testing.assert_array_equal(
            got, ndimage.binary_dilation(mask, structure=ball(radius)))


@pytest.mark.parametrize("radius", RADII)
def test_erode_ball_is_the_distance_threshold_inside(radius):
    for mask in _masks(int(radius * 3)):
        mask = dilate_ball(mask, 2.0)  # something with an inside to erode
        np.testing.assert_array_equal(erode_ball(mask, radius),
                                      ndimage.distance_transform_edt(mask) > radius)


def test_empty_and_full_masks():
    empty = np.zeros((4, 5, 6), bool)
    assert not dilate_ball(empty, 2.0).any()
    assert not erode_ball(empty, 2.0).any()
    np.testing.assert_array_equal(dilate_ball(~empty, 2.0), ~empty)
    np.testing.assert_array_equal(erode_ball(~empty, 2.0), ~empty)  # no outside voxel


def test_fill_holes_is_binary_fill_holes():
    for seed in range(4):
        rng = np.random.default_rng(seed)
        mask = ndimage.gaussian_filter(rng.random((21, 18, 16)), 1.5) > 0.48
        mask[5:12, 5:12, 5:12] = True
        mask[7:10, 7:10, 7:10] = False  # a cavity: filled
        got = fill_holes(mask)
        np.testing.assert_array_equal(got, ndimage.binary_fill_holes(mask))
        assert got[8, 8, 8]
    assert not fill_holes(np.zeros((3, 4, 5), bool)).any()
