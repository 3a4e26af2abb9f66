"""Tests for hairgraph.hair.grid: grid construction, index maps, trilinear sampling, blocks."""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from hairgraph.hair.grid import Grid, block_any, block_fraction, block_mean, block_sum


def _random_points(rng, n=500):
    return rng.uniform([-37.0, 5.0, -20.0], [52.0, 90.0, 33.0], size=(n, 3))


def test_around_is_symmetric_aligned_and_padded():
    rng = np.random.default_rng(0)
    pts = _random_points(rng)
    g = Grid.around(pts, 2.0, pad_mm=10.0, symmetric_x=True, align=4)
    assert g.is_symmetric_x
    assert np.all(g.dims % 4 == 0)
    faces = (g.origin - 0.5 * g.spacing) / (4 * g.spacing)
    np.testing.assert_allclose(faces, np.round(faces), atol=1e-9)
    lo = g.origin - 0.5 * g.spacing
    hi = g.upper + 0.5 * g.spacing
    assert np.all(pts.min(0) - 10.0 >= lo - 1e-9) and np.all(pts.max(0) + 10.0 <= hi + 1e-9)
    assert hi[0] == pytest.approx(-lo[0])
    # Without symmetry the box hugs the points (up to one 8 mm alignment block per side).
    g2 = Grid.around(pts, 2.0, symmetric_x=False)
    width = pts[:, 0].max() - pts[:, 0].min() + 20.0
    assert width <= g2.dims[0] * 2.0 <= width + 16.0
    assert g2.dims[0] < g.dims[0]


def test_world_index_roundtrip_and_voxel_centres():
    g = Grid(origin=[-3.0, 1.0, 2.5], spacing=0.5, dims=[4, 5, 6])
    idx = np.array([[0, 0, 0], [3, 4, 5], [1.25, 2.5, 0.75]])
    w = g.index_to_world(idx)
    np.testing.assert_allclose(w[0], g.origin)
    np.testing.assert_allclose(w[1], g.upper)
    np.testing.assert_allclose(g.world_to_index(w), idx)
    c = g.voxel_centres()
    assert c.shape == (4, 5, 6, 3)
    np.testing.assert_allclose(c[2, 3, 4], g.origin + 0.5 * np.array([2, 3, 4]))


def test_trilinear_is_exact_on_linear_functions():
    rng = np.random.default_rng(1)
    g = Grid(origin=[-10.0, 0.0, 5.0], spacing=2.0, dims=[9, 7, 11])
    c = g.voxel_centres()
    a = np.array([0.3, -1.2, 2.0])
    scalar = c @ a + 4.0
    vec = np.stack([scalar, -2 * c[..., 0] + 1, c[..., 2]], axis=-1)
    pts = rng.uniform(g.origin, g.upper, size=(1000, 3))
    np.testing.assert_allclose(g.trilinear(scalar, pts), pts @ a + 4.0, atol=1e-9)
    want = np.stack([pts @ a + 4.0, -2 * pts[:, 0] + 1, pts[:, 2]], axis=-1)
    np.testing.assert_allclose(g.trilinear(vec, pts), want, atol=1e-9)
    # Voxel centres, including the last one, are inside and reproduce the stored values.
    corners = np.array([g.origin, g.upper])
    np.testing.assert_allclose(g.trilinear(scalar, corners), [scalar[0, 0, 0], scalar[-1, -1, -1]])


def test_trilinear_matches_map_coordinates_on_random_volume():
    rng = np.random.default_rng(2)
    g = Grid(origin=[1.0, 2.0, 3.0], spacing=1.5, dims=[12, 10, 8])
    vol = rng.standard_normal(g.shape + (3,)).astype(np.float32)
    pts = rng.uniform(g.origin, g.upper, size=(400, 3))
    got = g.trilinear(vol, pts)
    u = g.world_to_index(pts).T
    want = np.stack([map_coordinates(vol[..., k], u, order=1) for k in range(3)], axis=-1)
    assert got.dtype == np.float32
    np.testing.assert_allclose(got, want, atol=1e-5)


def test_trilinear_fill_outside_and_shape():
    g = Grid(origin=[0.0, 0.0, 0.0], spacing=1.0, dims=[3, 3, 3])
    vol = np.ones(g.shape)
    pts = np.array([[[1.0, 1.0, 1.0], [-0.01, 1.0, 1.0]], [[1.0, 2.01, 1.0], [2.0, 2.0, 2.0]]])
    out = g.trilinear(vol, pts, fill=-5.0)
    assert out.shape == (2, 2)
    np.testing.assert_allclose(out, [[1.0, -5.0], [-5.0, 1.0]])


def test_trilinear_singleton_axis_and_bad_shape():
    g = Grid(origin=[0.0, 0.0, 0.0], spacing=1.0, dims=[4, 1, 4])
    x = g.voxel_centres()
    vol = x[..., 0] + 2 * x[..., 2]
    pts = np.array([[1.5, 0.0, 2.25], [0.2, 0.0, 3.0]])
    np.testing.assert_allclose(g.trilinear(vol, pts), pts[:, 0] + 2 * pts[:, 2])
    with pytest.raises(ValueError):
        g.trilinear(np.zeros((4, 2, 4)), pts)


def test_downsample_grid_and_block_mean_of_linear_function():
    g = Grid.around(np.array([[-30.0, -10.0, -20.0], [25.0, 40.0, 15.0]]), 2.0)
    c8 = g.downsample(4)
    assert c8.spacing == 8.0 and np.array_equal(c8.dims, g.dims // 4)
    assert c8.is_symmetric_x
    lin = g.voxel_centres() @ np.array([1.0, -0.5, 0.25])
    np.testing.assert_allclose(
        block_mean(lin, 4), c8.voxel_centres() @ np.array([1.0, -0.5, 0.25]), atol=1e-4
    )


def test_block_reductions_with_padding():
    m = np.zeros((5, 4, 4), bool)
    m[0, 0, 0] = True
    m[4, 3, 3] = True  # in the padded last block along x
    m[2:4, 2:4, 2:4] = True
    assert block_sum(m, 2).shape == (3, 2, 2)
    assert block_sum(m, 2)[1, 1, 1] == 8 and block_sum(m, 2)[0, 0, 0] == 1
    anyb = block_any(m, 2)
    assert anyb[0, 0, 0] and anyb[2, 1, 1] and not anyb[0, 1, 0]
    frac = block_fraction(m, 2)
    assert frac[2, 1, 1] == pytest.approx(1 / 4)  # 1 of the 4 real voxels in that block
    assert frac[1, 1, 1] == 1.0 and frac[0, 0, 0] == pytest.approx(1 / 8)


def test_grid_validation_and_equality():
    with pytest.raises(ValueError):
        Grid(origin=[0, 0, 0], spacing=0.0, dims=[1, 1, 1])
    with pytest.raises(ValueError):
        Grid.around(np.zeros((0, 3)), 2.0)
    a = Grid(origin=[0, 0, 0], spacing=2.0, dims=[2, 3, 4])
    assert a == Grid(origin=[0.0, 0.0, 0.0], spacing=2.0, dims=(2, 3, 4))
    assert a != Grid(origin=[0.0, 0.0, 2.0], spacing=2.0, dims=(2, 3, 4))
    sub = a.crop([1, 1, 1], [1, 2, 3])
    np.testing.assert_allclose(sub.origin, [2.0, 2.0, 2.0])


def test_buffered_column_primitives_match_the_sampler():
    from hairgraph.hair.grid import (
        cell_of,
        cell_of_columns,
        corner_offsets,
        lerp_corners,
        lerp_corners_into,
        nearest_corner,
        trilinear_index,
    )

    rng = np.random.default_rng(3)
    g = Grid(origin=[0.0, 0.0, 0.0], spacing=1.0, dims=[6, 5, 7])
    vals = rng.standard_normal((g.size, 4)).astype(np.float32)
    u = rng.uniform(-1.0, 8.0, size=(300, 3)).astype(np.float32)
    base, frac, inside = cell_of(g.dims, u)
    n = u.shape[0]
    bufs = [np.empty((3, n), np.float32), np.empty((3, n), np.float32),
            np.empty((3, n), np.int64)]
    base_c, frac_c, inside_c = cell_of_columns(g.dims, np.ascontiguousarray(u.T), *bufs)
    assert frac_c is bufs[0]
    np.testing.assert_array_equal(base_c, base)
    np.testing.assert_array_equal(frac_c, frac.T)
    np.testing.assert_array_equal(inside_c, inside)
    # Channel-repeated fractions on (8, N * C) rows give the (8, N, C) blend bit for bit.
    corners = np.take(vals, corner_offsets(g.dims)[:, None] + base[None, :], axis=0)
    rep = np.repeat(frac_c, 4, axis=1)
    flat = lerp_corners_into(corners.reshape(8, -1), rep[0], rep[1], rep[2],
                             np.empty((4, 4 * n), np.float32), np.empty((2, 4 * n), np.float32),
                             np.empty(4 * n, np.float32))
    want = lerp_corners(corners, frac)
    np.testing.assert_array_equal(flat.reshape(n, 4), want)
    want[~inside] = 0.0
    np.testing.assert_array_equal(trilinear_index(vals, g.dims, u), want)
    # Nearest corner: the corner whose value is the sample at a rounded position.
    k = nearest_corner(frac_c)
    near = corners[k, np.arange(n)]
    rounded = np.minimum(np.floor(np.clip(u, 0, g.dims - 1)), g.dims - 2) + (frac >= 0.5)
    np.testing.assert_allclose(near, trilinear_index(vals, g.dims, rounded), atol=1e-6)
