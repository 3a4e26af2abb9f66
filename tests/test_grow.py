"""Tests for hairgraph.hair.grow: streamlines of analytic fields, stop rules, regrowth from a
field built from strands, mirroring."""

import numpy as np
import pytest

from hairgraph.hair.field import OrientationField, field_from_strands, mirror_field, normalize
from hairgraph.hair.grid import Grid
from hairgraph.hair.grow import (
    STOP_GRID,
    STOP_HEAD,
    STOP_LENGTH,
    STOP_OCCUPANCY,
    STOP_TURN,
    STOP_WEAK,
    grow_strands,
    mean_closest_point_distance,
    mirror_strands,
)

from synthetic import helix_strands  # noqa: E402


def make_field(grid: Grid, direction: np.ndarray, occupancy: np.ndarray | None = None):
    occ = np.ones(grid.shape, bool) if occupancy is None else occupancy
    d = direction.astype(np.float32)
    return OrientationField(grid, d, occ, occ.copy(), np.ones(grid.shape, np.float32))


def uniform_field(grid: Grid, v, occupancy=None):
    d = np.broadcast_to(np.asarray(v, np.float32), grid.shape + (3,)).copy()
    return make_field(grid, d, occupancy)


BOX = Grid(origin=[-40.0, -40.0, -40.0], spacing=2.0, dims=[41, 41, 41])


def circular_field(grid: Grid) -> OrientationField:
    """Unit tangents of circles about the y axis: (-z, 0, x) / r."""
    c = grid.voxel_centres()
    r = np.hypot(c[..., 0], c[..., 2])
    d = np.stack([-c[..., 2], np.zeros_like(r), c[..., 0]], axis=-1)
    d /= np.maximum(r, 1e-9)[..., None]
    return make_field(grid, d, (r > 5) & (r < 75))


def sphere_sdf(radius: float, centre=(0.0, 0.0, 0.0)):
    centre = np.asarray(centre, float)

    def sdf(p):
        q = p - centre
        r = np.linalg.norm(q, axis=1)
        return r - radius, q / np.maximum(r, 1e-9)[:, None]

    return sdf


def test_uniform_flow_gives_straight_strands_with_the_normal_kink():
    f = uniform_field(BOX, [0.0, 1.0, 0.0])
    roots = np.array([[0.0, -30.0, 0.0], [10.0, -35.0, -5.0]])
    normals = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    g = grow_strands(f, roots, normals, samples=50, max_length_mm=40.0)
    assert g.valid.all() and (g.stop_reason == STOP_LENGTH).all()
    np.testing.assert_allclose(g.length_mm, 40.0, atol=1e-3)
    # Analytic path: 2 mm along the unit normal, then straight along +y.
    n = normalize(normals)
    for i in range(2):
        kink = roots[i] + 2.0 * n[i]
        s = np.linspace(0.0, 40.0, 50)
        ana = np.where(
            (s <= 2.0)[:, None],
            roots[i] + s[:, None] * n[i],
            kink + (s - 2.0)[:, None] * np.array([0.0, 1.0, 0.0]),
        )
        assert np.abs(g.points[i] - ana).max() < 0.5
    np.testing.assert_allclose(g.points[0, :, [0, 2]], 0.0, atol=1e-4)


def test_growing_on_along_a_direction_continues_it():
    """start="along": a strand goes on from a point as if it had come along the given
    direction: 2 steps along it, then the field, with the turn rules counting from it (a
    90-degree turn is averaged into a 45-degree step); from a root, the scalp rule's d0 has
    the field's direction already, and the strand turns at once."""
    f = uniform_field(BOX, [0.0, 1.0, 0.0])
    start, x = np.array([[0.0, -30.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    y, diagonal = np.array([0.0, 1.0, 0.0]), np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    s = np.linspace(0.0, 20.0, 41)[:, None]
    kink = start[0] + 2.0 * x[0]
    along = np.where(s <= 2.0, start + s * x,
                     np.where(s <= 3.0, kink + (s - 2.0) * diagonal,
                              kink + diagonal + (s - 3.0) * y))
    from_root = np.where(s <= 2.0, start + s * x, kink + (s - 2.0) * y)
    g = grow_strands(f, start, 3.0 * x, samples=41, max_length_mm=20.0, start="along")
    assert g.valid.all() and g.stop_reason[0] == STOP_LENGTH
    np.testing.assert_allclose(g.length_mm, 20.0, atol=1e-3)
    assert np.abs(g.points[0] - along).max() < 0.05
    root = grow_strands(f, start, x, samples=41, max_length_mm=20.0)
    assert np.abs(root.points[0] - from_root).max() < 0.05
    # However short the limit, a tail is at least its first step (min_length_mm 0).
    g = grow_strands(f, start, y[None], samples=5, max_length_mm=1e-3, min_length_mm=0.0,
                     start="along")
    assert g.valid.all() and 0.0 < g.length_mm[0] <= 1.0 + 1e-6
    with pytest.raises(ValueError, match="start"):
        grow_strands(f, start, x, start="tip")


def test_a_root_grows_the_same_strand_among_any_other_roots():
    """Grow relies on it to grow only the strands it does not keep: strands with different
    limits and stop rules (the grid's edge, the sphere, a turn, their lengths) come out the
    same grown alone, in a subset or all together, in any order, to float32 rounding (the
    working set's size can move a value by an ulp)."""
    rng = np.random.default_rng(3)
    f = circular_field(BOX)
    n = 64
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    radius = rng.uniform(8.0, 45.0, n)  # some circles leave the grid
    roots = np.stack([radius * np.cos(angle), rng.uniform(-8.0, 8.0, n),
                      radius * np.sin(angle)], axis=1)
    normals = rng.normal(size=(n, 3))
    limits = rng.uniform(5.0, 300.0, n)
    sdf = sphere_sdf(10.0, centre=(0.0, 0.0, 25.0))  # in some circles' way

    def grow(rows):
        return grow_strands(f, roots[rows], normals[rows], samples=32, sdf=sdf,
                            max_length_mm=limits[rows], compact_every=7)

    every = grow(np.arange(n))
    assert {STOP_GRID, STOP_HEAD, STOP_LENGTH} <= set(every.stop_reason.tolist())
    for rows in (rng.permutation(n)[:17], np.array([5]), rng.permutation(n)):
        some = grow(rows)
        np.testing.assert_allclose(some.points, every.points[rows], rtol=0, atol=1e-4)
        np.testing.assert_array_equal(some.valid, every.valid[rows])
        np.testing.assert_allclose(some.length_mm, every.length_mm[rows], rtol=1e-6)
        np.testing.assert_array_equal(some.stop_reason, every.stop_reason[rows])


def test_roots_and_along_starts_grow_together_as_apart():
    """A mixed ``start`` (an (R,) bool array) grows each strand as its own kind grows alone,
    with its own min_length_mm, to float32 rounding."""
    rng = np.random.default_rng(4)
    f = circular_field(BOX)
    n = 40
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    radius = rng.uniform(8.0, 45.0, n)
    points = np.stack([radius * np.cos(angle), rng.uniform(-8.0, 8.0, n),
                       radius * np.sin(angle)], axis=1)
    directions = rng.normal(size=(n, 3))
    limits = rng.uniform(2.0, 200.0, n)
    along = rng.random(n) < 0.5
    # 4.5, not 5 mm: strands leaving the grid after 5 steps of 1 mm are exactly 5 mm long,
    # and an ulp of the working set's size would decide their validity
    min_length = np.where(along, 0.0, 4.5)
    kw = dict(samples=24, sdf=sphere_sdf(10.0, centre=(0.0, 0.0, 25.0)))
    mixed = grow_strands(f, points, directions, max_length_mm=limits, start=along,
                         min_length_mm=min_length, **kw)
    for kind, rows in (("along", along), ("root", ~along)):
        apart = grow_strands(f, points[rows], directions[rows], max_length_mm=limits[rows],
                             start=kind, min_length_mm=min_length[rows][0], **kw)
        got = mixed.take(rows)
        np.testing.assert_allclose(got.points, apart.points, rtol=0, atol=1e-4)
        np.testing.assert_array_equal(got.valid, apart.valid)
        np.testing.assert_array_equal(got.stop_reason, apart.stop_reason)
    assert {STOP_GRID, STOP_HEAD, STOP_LENGTH} <= set(mixed.stop_reason.tolist())
    with pytest.raises(ValueError, match="start must be"):
        grow_strands(f, points, directions, start=along[:-1], **kw)
    with pytest.raises(ValueError, match="start must be"):
        grow_strands(f, points, directions, start=along.astype(int), **kw)
    with pytest.raises(ValueError, match="min_length_mm"):
        grow_strands(f, points, directions, min_length_mm=min_length[:3], **kw)


def test_circular_flow_reproduces_circles():
    grid = Grid(origin=[-80.0, -20.0, -80.0], spacing=2.0, dims=[81, 21, 81])
    f = circular_field(grid)
    radii = np.array([20.0, 40.0, 60.0])
    roots = np.stack([radii, np.zeros(3), np.zeros(3)], axis=1)
    normals = np.tile([0.0, 0.0, 1.0], (3, 1))  # the circle's tangent at the root
    g = grow_strands(f, roots, normals, max_length_mm=200.0)
    assert g.valid.all()
    p = g.points.astype(np.float64)
    radial = np.abs(np.hypot(p[..., 0], p[..., 2]) - radii[:, None])
    assert radial.max() < 0.5  # every point lies within 0.5 mm of its analytic circle
    np.testing.assert_allclose(p[..., 1], 0.0, atol=1e-4)
    s = np.linspace(0.0, 200.0, 100)
    ana = np.stack([40 * np.cos(s / 40), np.zeros_like(s), 40 * np.sin(s / 40)], axis=-1)
    assert np.linalg.norm(p[1] - ana, axis=1).max() < 0.5  # and at the right arc length


def test_regrowing_from_the_field_of_strands_reproduces_them():
    pts = helix_strands(1500)
    grid = Grid.around(pts, 2.0)
    f = field_from_strands(pts, None, grid)
    roots = pts[:, 0]
    normals = normalize(pts[:, 1] - pts[:, 0])
    g = grow_strands(f, roots, normals, max_length_mm=105.0)  # L_max = 1.05 x longest
    assert g.valid.mean() > 0.98
    v = g.valid
    assert mean_closest_point_distance(g.points[v], pts) <= 2.0
    assert mean_closest_point_distance(pts, g.points[v]) <= 2.0
    # Capped at the source length, strand i also matches source strand i point by point.
    g = grow_strands(f, roots, normals, max_length_mm=100.0)
    per_strand = np.linalg.norm(g.points[v] - pts[v], axis=-1).mean(axis=1)
    assert np.median(per_strand) < 1.0


def test_stop_when_leaving_the_occupancy():
    c = BOX.voxel_centres()
    occ = c[..., 1] <= 10.0
    f = uniform_field(BOX, [0.0, 1.0, 0.0], occ)
    g = grow_strands(f, np.array([[0.0, -30.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    assert g.stop_reason[0] == STOP_OCCUPANCY
    # Trilinear occupancy >= 0.5 up to half a voxel past the last occupied centre (y = 10).
    tip = g.points[0, -1, 1]
    assert 10.0 <= tip <= 11.0 + 1e-4
    assert g.length_mm[0] == pytest.approx(tip + 30.0, abs=1e-3)


def test_stop_when_leaving_the_grid():
    f = uniform_field(BOX, [1.0, 0.0, 0.0])
    g = grow_strands(f, np.array([[20.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]))
    assert g.stop_reason[0] == STOP_GRID
    assert g.points[0, -1, 0] <= BOX.upper[0] + 1e-4
    assert g.points[0, -1, 0] > BOX.upper[0] - 1.0


def test_max_length_and_min_length():
    f = uniform_field(BOX, [0.0, 1.0, 0.0])
    g = grow_strands(f, np.array([[0.0, -30.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]),
                     max_length_mm=17.5)
    assert g.stop_reason[0] == STOP_LENGTH
    assert 16.5 <= g.length_mm[0] <= 17.5
    # Per-root limits.
    roots = np.array([[0.0, -30.0, 0.0], [5.0, -30.0, 0.0], [9.0, -30.0, 0.0]])
    g = grow_strands(f, roots, np.tile([0.0, 1.0, 0.0], (3, 1)),
                     max_length_mm=np.array([10.0, 30.0, 4.0]))
    np.testing.assert_allclose(g.length_mm, [10.0, 30.0, 0.0], atol=1e-3)
    assert g.valid.tolist() == [True, True, False]  # 4 mm < min_length_mm
    # Roots outside the hair volume give empty (invalid) strands: copies of the root.
    occ = np.zeros(BOX.shape, bool)
    root = np.array([[1.0, 2.0, 3.0]])
    g = grow_strands(uniform_field(BOX, [0.0, 1.0, 0.0], occ), root, np.array([[0.0, 1.0, 0.0]]))
    assert not g.valid[0] and g.length_mm[0] == 0.0
    np.testing.assert_allclose(g.points[0], np.repeat(root, 100, axis=0))


def test_head_collision_stops_strands_pushing_into_a_sphere():
    c = BOX.voxel_centres()
    inward = -normalize(c)  # hair that wants to grow into the head
    f = make_field(BOX, inward)
    sdf = sphere_sdf(15.0)
    root = np.array([[0.0, 30.0, 0.0]])
    g = grow_strands(f, root, np.array([[0.0, -1.0, 0.0]]), sdf=sdf)
    assert g.stop_reason[0] == STOP_HEAD
    d, _ = sdf(g.points[0].astype(np.float64))
    assert d.min() > 0.4  # never inside the head (clearance eps = 1 mm, within float slack)
    assert g.points[0, -1, 1] == pytest.approx(16.0, abs=1.0)


def test_head_collision_projects_and_slides_around_the_head():
    f = uniform_field(BOX, [0.0, -1.0, 0.0])  # falling hair
    sdf = sphere_sdf(15.0)
    roots = np.array([[6.0, 30.0, 0.0], [0.0, 30.0, 7.0]])
    g = grow_strands(f, roots, np.tile([0.0, -1.0, 0.0], (2, 1)), sdf=sdf, max_length_mm=80.0)
    assert g.valid.all()
    d, _ = sdf(g.points.reshape(-1, 3).astype(np.float64))
    assert d.min() > 0.4
    assert (g.points[:, -1, 1] < -15.0).all()  # they went around the sphere and fell below it


def test_sharp_turn_stops_and_moderate_turn_bends():
    c = BOX.voxel_centres()
    up = c[..., 1] < 0
    d = np.zeros(BOX.shape + (3,), np.float32)
    d[..., 1] = np.where(up, 1.0, -1.0)  # 180 degree reversal at y = 0
    g = grow_strands(make_field(BOX, d), np.array([[0.0, -20.0, 0.0]]),
                     np.array([[0.0, 1.0, 0.0]]))
    assert g.stop_reason[0] == STOP_TURN
    assert -2.0 < g.points[0, -1, 1] < 2.0
    d2 = np.zeros_like(d)
    d2[..., 1] = up
    d2[..., 0] = ~up  # 90 degree bend: averaged, not stopped
    g2 = grow_strands(make_field(BOX, d2), np.array([[-20.0, -20.0, 0.0]]),
                      np.array([[0.0, 1.0, 0.0]]), max_length_mm=50.0)
    assert g2.stop_reason[0] == STOP_LENGTH
    tail = g2.points[0, -10:]
    np.testing.assert_allclose(normalize(tail[-1] - tail[0]), [1.0, 0.0, 0.0], atol=1e-3)


def test_weak_field_stops():
    c = BOX.voxel_centres()
    d = np.zeros(BOX.shape + (3,), np.float32)
    d[..., 1] = c[..., 1] < 5.0  # no direction above y = 5
    g = grow_strands(make_field(BOX, d), np.array([[0.0, -20.0, 0.0]]),
                     np.array([[0.0, 1.0, 0.0]]))
    assert g.stop_reason[0] == STOP_WEAK
    assert 4.0 <= g.points[0, -1, 1] <= 7.0


def test_line_field_growth_ignores_signs():
    rng = np.random.default_rng(5)
    sign = rng.choice([-1.0, 1.0], size=BOX.shape)
    d = np.zeros(BOX.shape + (3,), np.float32)
    d[..., 1] = sign
    f = make_field(BOX, d)
    roots = np.array([[0.0, -35.0, 0.0], [7.0, -30.0, 3.0]])
    normals = np.tile([0.0, 1.0, 0.0], (2, 1))
    g = grow_strands(f, roots, normals, directed=False, max_length_mm=50.0)
    assert (g.stop_reason == STOP_LENGTH).all()
    np.testing.assert_allclose(g.points[:, -1, 1], roots[:, 1] + 50.0, atol=1e-3)
    directed = grow_strands(f, roots, normals, max_length_mm=50.0)
    assert (directed.length_mm < 40.0).all()


def test_mirror_strands_reflects_and_is_an_involution():
    rng = np.random.default_rng(6)
    pts = rng.standard_normal((6, 5, 3)).astype(np.float32)
    valid = np.array([True, False, True, True, False, True])
    sigma = np.array([3, 2, 1, 0, 5, 4])
    m, mv = mirror_strands(pts, valid, sigma)
    for i in range(6):
        np.testing.assert_array_equal(m[i], pts[sigma[i]] * [-1, 1, 1])
        assert mv[i] == valid[sigma[i]]
    m2, mv2 = mirror_strands(m, mv, sigma)
    np.testing.assert_array_equal(m2, pts)
    np.testing.assert_array_equal(mv2, valid)
    with pytest.raises(ValueError):
        mirror_strands(pts, valid, np.array([0, 0, 1, 2, 3, 4]))


def test_growing_in_the_mirrored_field_gives_the_mirrored_strands():
    g = Grid.around(np.array([[-40.0, -40.0, -40.0], [40.0, 40.0, 40.0]]), 2.0)
    c = g.voxel_centres()
    d = normalize(np.stack([0.4 + 0.01 * c[..., 1], np.ones(g.shape), 0.02 * c[..., 0]], -1))
    occ = np.linalg.norm(c, axis=-1) < 38
    f = make_field(g, d, occ)
    rng = np.random.default_rng(7)
    half = rng.uniform([2.0, -30.0, -10.0], [15.0, -20.0, 10.0], size=(20, 3))
    roots = np.concatenate([half, half * [-1, 1, 1]])
    sigma = np.concatenate([np.arange(20, 40), np.arange(20)])
    normals = np.tile([0.0, 1.0, 0.0], (40, 1))
    grown = grow_strands(f, roots, normals, max_length_mm=60.0)
    mirrored = grow_strands(mirror_field(f), roots, normals, max_length_mm=60.0)
    want, want_valid = mirror_strands(grown.points, grown.valid, sigma)
    np.testing.assert_array_equal(mirrored.valid, want_valid)
    np.testing.assert_allclose(mirrored.points, want, atol=1e-3)


def test_mean_closest_point_distance():
    t = np.linspace(0.0, 100.0, 1001)
    a = np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    b = a + [0.0, 3.0, 0.0]
    assert mean_closest_point_distance(a, b) == pytest.approx(3.0)
    c = np.concatenate([b, a[:10] + [0.0, 0.0, 0.0]])
    assert mean_closest_point_distance(a, c) < 3.0
    assert mean_closest_point_distance(c, a) == pytest.approx(3.0 * 1001 / 1011)
    sym = mean_closest_point_distance(a, c, symmetric=True)
    assert sym == pytest.approx(0.5 * (mean_closest_point_distance(a, c) + 3.0 * 1001 / 1011))


def test_bad_inputs():
    f = uniform_field(BOX, [0.0, 1.0, 0.0])
    with pytest.raises(ValueError):
        grow_strands(f, np.zeros((3, 3)), np.zeros((2, 3)))
    empty = grow_strands(f, np.zeros((0, 3)), np.zeros((0, 3)))
    assert empty.points.shape == (0, 100, 3)
