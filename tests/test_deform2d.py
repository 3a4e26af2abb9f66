"""Deform2D's algorithm (paper Eq. 6, ALGORITHMS §7) on maps with known flows: constant
angles and a circular swirl, against a direct least-squares implementation of Eq. 6."""

import numpy as np
import pytest

from hairgraph.hair.camera import PinholeCamera, WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.deform2d import (
    ANCHORS,
    SOLVERS,
    FixedRootSystem,
    deform_projected,
    deform_strands,
    map_directions,
    mean_orientation_error,
    spatial_order,
    system_matrix,
)
from hairgraph.hair.orientation2d import double_angle, sample_orientation

SIZE = 256
CENTRE = (SIZE - 1) / 2.0


def constant_map(theta, size=SIZE, conf=1.0):
    """(size, size, 2) double-angle map of one orientation ``theta`` (rad)."""
    return double_angle(np.full((size, size), theta), np.full((size, size), conf))


def swirl_theta(size=SIZE):
    """Orientations of circles about the image centre (tangent = radial + 90°)."""
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    return np.mod(np.arctan2(v - CENTRE, u - CENTRE) + np.pi / 2, np.pi)


def swirl_map(size=SIZE):
    return double_angle(swirl_theta(size), np.ones((size, size)))


def straight(root, angle, n, step):
    """(n, 2) px: a straight strand from ``root`` along ``angle`` (rad), ``step`` px apart."""
    t = np.arange(n)[:, None] * step
    return np.asarray(root, float) + t * np.array([np.cos(angle), np.sin(angle)])


def tangent_errors(uv, theta_fn):
    """(segments,) angles (deg, [0, 90]) between segments and the analytic orientation
    ``theta_fn(midpoints)``."""
    o = np.diff(uv, axis=-2)
    mid = uv[..., :-1, :] + 0.5 * o
    d = np.mod(np.arctan2(o[..., 1], o[..., 0]) - theta_fn(mid), np.pi)
    return np.degrees(np.minimum(d, np.pi - d)).reshape(-1)


def swirl_fn(mid):
    return np.arctan2(mid[..., 1] - CENTRE, mid[..., 0] - CENTRE) + np.pi / 2


def reference_flow(uv, dmap, iterations, alpha1, alpha2, anchor, max_angle=75.0, tether=0.0):
    """Eq. 6 for one strand, straight from the energy: each iteration solves the stacked
    residuals [p − p̄; √α₁ (Dp − M); √α₂ Lp; √τ (p − p⁽⁰⁾)] by least squares with p_0 fixed
    (§7.1, §7.3; the tether τ is hairgraph's)."""
    p = np.array(uv, dtype=np.float64)
    n = len(p)
    eye = np.eye(n)
    rows = np.vstack([eye, np.sqrt(alpha1) * np.diff(eye, axis=0),
                      np.sqrt(alpha2) * np.diff(eye, n=2, axis=0), np.sqrt(tether) * eye])
    initial = p.copy()
    for _ in range(iterations):
        o = p[1:] - p[:-1]
        theta, conf = sample_orientation(dmap, p[:-1] + 0.5 * o)
        m = np.stack([np.cos(theta), np.sin(theta)], axis=1).astype(np.float64)
        dot = np.sum(m * o, axis=1)
        c = np.minimum(conf.astype(np.float64), 1.0)
        c[np.abs(dot) < np.cos(np.radians(max_angle)) * np.linalg.norm(o, axis=1)] = 0.0
        m *= np.where(dot >= 0, 1.0, -1.0)[:, None]
        big_m = c[:, None] * np.linalg.norm(o, axis=1).mean() * m + (1 - c[:, None]) * o
        bar = p if anchor == "iteration" else initial
        target = np.vstack([bar, np.sqrt(alpha1) * big_m, np.zeros((n - 2, 2)),
                            np.sqrt(tether) * initial])
        x, *_ = np.linalg.lstsq(rows[:, 1:], target - rows[:, :1] * p[0], rcond=None)
        p = np.vstack([p[:1], x])
    return p


# --------------------------------------------------------------------------------------------
# The constant system
# --------------------------------------------------------------------------------------------


def test_system_matrix_is_the_pentadiagonal_of_section_7_2():
    a = system_matrix(8, 10.0, 10.0)
    np.testing.assert_array_equal(a, a.T)
    np.testing.assert_allclose(np.diag(a), [21, 71, 81, 81, 81, 81, 71, 21])
    np.testing.assert_allclose(np.diag(a, 1), [-30, -50, -50, -50, -50, -50, -30])
    np.testing.assert_allclose(np.diag(a, 2), np.full(6, 10.0))
    assert np.all(np.triu(a, 3) == 0)
    np.testing.assert_allclose(system_matrix(2, 3.0, 5.0), [[4, -3], [-3, 4]])  # no curvature


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("n", [2, 3, 5, 100])
def test_every_solver_solves_the_root_eliminated_system(solver, n):
    rng = np.random.default_rng(n)
    system = FixedRootSystem(n, 10.0, 7.0, solver)
    a = system_matrix(n, 10.0, 7.0)
    rhs = rng.normal(size=(n - 1, 600))  # more columns than one substitution block
    expected = np.linalg.solve(a[1:, 1:], rhs)
    np.testing.assert_allclose(system.solve(rhs.copy()), expected, atol=1e-10)
    out = np.empty_like(rhs)
    assert system.solve(rhs, out=out) is out
    np.testing.assert_allclose(out, expected, atol=1e-10)
    np.testing.assert_array_equal(system.coupling, a[1:, 0])


# --------------------------------------------------------------------------------------------
# Against the direct implementation
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("anchor", ANCHORS)
def test_each_reading_of_p_bar_matches_the_direct_implementation(anchor):
    dmap = swirl_map()
    uv = straight((150.0, 120.0), 0.9, 24, 2.0)
    expected = reference_flow(uv, dmap, 30, 10.0, 10.0, anchor)
    got = deform_projected(uv[None], dmap, iterations=30, anchor=anchor)[0]
    assert np.abs(got - uv).max() > 1.0  # it moved
    np.testing.assert_allclose(got, expected, atol=1e-4)


@pytest.mark.parametrize("anchor", ANCHORS)
@pytest.mark.parametrize("solver", SOLVERS)
def test_the_tether_matches_the_direct_implementation(anchor, solver):
    dmap = swirl_map()
    uv = straight((150.0, 120.0), 0.9, 24, 2.0)
    expected = reference_flow(uv, dmap, 30, 10.0, 10.0, anchor, tether=0.4)
    got = deform_projected(uv[None], dmap, iterations=30, anchor=anchor, tether=0.4,
                           solver=solver)[0]
    np.testing.assert_allclose(got, expected, atol=1e-4)
    untethered = deform_projected(uv[None], dmap, iterations=30, anchor=anchor)[0]
    assert np.abs(got - untethered).max() > 0.1  # the tether changed the flow


def test_the_tether_bounds_the_drift_and_keeps_the_local_alignment():
    # Strands across a constant horizontal flow: untethered, the per-iteration reading turns
    # them toward it and their tips drift far; the tether holds the tips near their start,
    # yet the segments still turn toward the flow.
    dmap = constant_map(0.0)
    uv = np.stack([straight((60.0 + 12 * k, 40.0), np.radians(70), 60, 3.0) for k in range(8)])
    drift, error = [], []
    for tether in (0.0, 0.3, 3.0):
        out = deform_projected(uv, dmap, iterations=100, tether=tether)
        drift.append(np.linalg.norm(out[:, -1] - uv[:, -1], axis=1).mean())
        error.append(mean_orientation_error(out, dmap))
    before = mean_orientation_error(uv, dmap)
    assert drift[0] > drift[1] > drift[2] > 0.0
    assert error[0] < error[1] < error[2] < before
    with pytest.raises(ValueError, match="tether"):
        deform_projected(uv, dmap, tether=-1.0)


def test_the_readings_differ_and_the_per_iteration_one_moves_further():
    dmap = swirl_map()
    uv = straight((150.0, 120.0), 0.9, 24, 2.0)[None]
    per_iteration = deform_projected(uv, dmap, iterations=60, anchor="iteration")
    initial = deform_projected(uv, dmap, iterations=60, anchor="initial")
    moved = [np.abs(x - uv).max() for x in (per_iteration, initial)]
    assert moved[0] > 2 * moved[1] > 0


@pytest.mark.parametrize("solver", SOLVERS)
def test_the_batched_solve_equals_per_strand_solves(solver):
    rng = np.random.default_rng(3)
    dmap = swirl_map()
    strands = np.stack([straight(rng.uniform(60, 190, 2), rng.uniform(0, 2 * np.pi), 12, 2.5)
                        + rng.normal(0, 0.4, (12, 2)) for _ in range(6)])
    batched = deform_projected(strands, dmap, iterations=20, solver=solver,
                               alpha_curvature=4.0)
    for s in range(len(strands)):
        np.testing.assert_allclose(batched[s], reference_flow(strands[s], dmap, 20, 10.0, 4.0,
                                                              "iteration"), atol=1e-4)


@pytest.mark.parametrize("solver", SOLVERS)
def test_threads_chunks_and_strand_order_do_not_change_the_result(solver):
    # 700 strands: several chunks of strands per thread, the last ones partial.
    rng = np.random.default_rng(8)
    strands = np.stack([straight(rng.uniform(40, 210, 2), rng.uniform(0, 2 * np.pi), 16, 2.0)
                        + rng.normal(0, 0.3, (16, 2)) for _ in range(700)])
    one = deform_projected(strands, swirl_map(), iterations=5, solver=solver, threads=1)
    two = deform_projected(strands, swirl_map(), iterations=5, solver=solver, threads=2)
    perm = rng.permutation(len(strands))
    shuffled = deform_projected(strands[perm], swirl_map(), iterations=5, solver=solver)
    assert np.abs(one - strands).max() > 0.1  # they moved
    if solver == "cholesky":  # compiled per column: bit for bit
        np.testing.assert_array_equal(two, one)
        np.testing.assert_array_equal(shuffled, one[perm])
    else:  # BLAS / LAPACK may round differently by column position
        np.testing.assert_allclose(two, one, atol=1e-9)
        np.testing.assert_allclose(shuffled, one[perm], atol=1e-9)
    with pytest.raises(ValueError, match="threads"):
        deform_projected(strands, swirl_map(), threads=0)


def test_spatial_order_is_a_permutation_that_keeps_neighbours_near():
    rng = np.random.default_rng(2)
    roots = rng.uniform(0, 512, (4000, 2))
    roots[:3] = [[np.nan, 5.0], [-40.0, 1e9], [600.0, -3.0]]  # off the image: clipped
    order = spatial_order(roots)
    np.testing.assert_array_equal(np.sort(order), np.arange(4000))
    hops = np.linalg.norm(np.diff(np.nan_to_num(roots[order]), axis=0), axis=1)
    random_hops = np.linalg.norm(np.diff(roots[3:], axis=0), axis=1)
    assert np.median(hops) < 0.2 * np.median(random_hops)


# --------------------------------------------------------------------------------------------
# Known flows
# --------------------------------------------------------------------------------------------


def test_a_strand_starting_across_a_constant_flow_ends_up_along_it():
    uv = straight((40.0, 40.0), np.radians(60.0), 20, 3.0)[None]
    out = deform_projected(uv, constant_map(0.0))
    err = tangent_errors(out, lambda mid: np.zeros(mid.shape[:-1]))
    assert tangent_errors(uv, lambda mid: np.zeros(mid.shape[:-1])).mean() == pytest.approx(60)
    assert err.mean() < 3.0 and err.max() < 6.0
    assert np.all(np.diff(out[0, :, 0]) > 0)  # it turned toward +u, the side it pointed to
    np.testing.assert_array_equal(out[:, 0], uv[:, 0])


def test_the_sign_of_the_map_follows_the_strand():
    """A vertical map: a strand pointing up (−v) stays pointing up; one pointing down, down."""
    dmap = constant_map(np.pi / 2)
    up = straight((100.0, 200.0), np.radians(-60.0), 16, 3.0)
    down = straight((100.0, 50.0), np.radians(120.0), 16, 3.0)
    out = deform_projected(np.stack([up, down]), dmap)
    assert np.all(np.diff(out[0, :, 1]) < 0) and np.all(np.diff(out[1, :, 1]) > 0)
    vertical = tangent_errors(out, lambda mid: np.full(mid.shape[:-1], np.pi / 2))
    assert vertical.mean() < 3.0


def test_local_waviness_along_a_constant_flow_is_straightened_within_3_degrees():
    """The issue's criterion, at the paper's sizes (100 samples, α₁ = α₂ = 10, 100
    iterations): strands that follow the flow overall with local turns of ±30° align."""
    rng = np.random.default_rng(0)
    s = np.arange(99)
    heading = 0.4 + np.radians(30) * np.sin(2 * np.pi * s / 25 + rng.uniform(0, 6, (40, 1)))
    seg = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    uv = np.concatenate([np.zeros((40, 1, 2)), np.cumsum(seg, axis=1)], axis=1)
    uv += rng.uniform(20, 120, (40, 1, 2))
    out = deform_projected(uv, constant_map(0.4))
    flow = lambda mid: np.full(mid.shape[:-1], 0.4)  # noqa: E731
    assert tangent_errors(uv, flow).mean() > 15.0
    assert tangent_errors(out, flow).mean() < 3.0


def test_a_swirl_halves_the_error_of_strands_tangent_at_their_root():
    rng = np.random.default_rng(1)
    r, phi = rng.uniform(30, 90, 60), rng.uniform(0, 2 * np.pi, 60)
    roots = CENTRE + np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)
    uv = np.stack([straight(root, a + np.pi / 2, 30, 1.5) for root, a in zip(roots, phi,
                                                                             strict=True)])
    out = deform_projected(uv, swirl_map())
    before, after = tangent_errors(uv, swirl_fn).mean(), tangent_errors(out, swirl_fn).mean()
    assert before > 10.0 and after < 0.5 * before
    # Following the circle keeps the samples near the root's radius.
    radius = np.linalg.norm(out - CENTRE, axis=-1)
    drift = np.abs(radius - r[:, None]).mean()
    assert drift < 0.5 * np.abs(np.linalg.norm(uv - CENTRE, axis=-1) - r[:, None]).mean()


def test_a_large_curvature_weight_keeps_a_straight_strand_straight():
    uv = straight((CENTRE + 60.0, CENTRE), np.pi / 2, 30, 2.0)[None]  # tangent to a circle

    def bend(out):  # largest distance of a sample from the root-tip chord, px
        chord = out[0, -1] - out[0, 0]
        rel = out[0] - out[0, 0]
        return np.abs(rel[:, 0] * chord[1] - rel[:, 1] * chord[0]).max() / np.hypot(*chord)

    soft = deform_projected(uv, swirl_map(), alpha_curvature=10.0)
    stiff = deform_projected(uv, swirl_map(), alpha_curvature=1e5)
    assert bend(soft) > 5.0  # it curls along the circle
    assert bend(stiff) < 0.1 * bend(soft) and bend(stiff) < 0.5


def test_the_root_never_moves():
    rng = np.random.default_rng(2)
    uv = rng.uniform(20, 230, (30, 1, 2)) + np.cumsum(rng.normal(0, 2, (30, 15, 2)), axis=1)
    uv[:, 0] = rng.uniform(20, 230, (30, 2))
    for anchor in ANCHORS:
        for solver in SOLVERS:
            out = deform_projected(uv, swirl_map(), iterations=10, anchor=anchor,
                                   solver=solver)
            np.testing.assert_array_equal(out[:, 0], uv[:, 0])
            assert np.abs(out[:, 1:] - uv[:, 1:]).max() > 0.1


def test_without_map_information_a_straight_strand_stays_put():
    """Off the image the map's confidence is 0, so M = o: a straight, evenly sampled strand
    is a fixed point of Eq. 6 (no curvature to remove)."""
    uv = np.stack([straight((-300.0, -200.0), 0.7, 20, 2.0),  # wholly outside the image
                   straight((100.0, 100.0), 0.7, 20, 2.0)])  # inside, on a zero-confidence map
    out = deform_projected(uv, constant_map(0.0, conf=0.0))
    np.testing.assert_allclose(out, uv, atol=1e-9)
    leaving = straight((200.0, 128.0), 0.0, 40, 2.0)[None]  # runs off the right edge
    out = deform_projected(leaving, constant_map(0.0))
    np.testing.assert_allclose(out, leaving, atol=1e-9)  # along the flow inside, M = o outside


def test_map_directions_are_unit_vectors_of_the_map_angle():
    dmap = double_angle(np.full((8, 8), np.radians(30.0)), np.full((8, 8), 0.5))
    m, conf = map_directions(dmap, np.array([[[3.0, 4.0], [2.5, 1.5]], [[100.0, 2.0]] * 2]))
    assert m.shape == (2, 2, 2) and conf.shape == (2, 2)
    np.testing.assert_allclose(m[0], [[np.cos(np.pi / 6), 0.5]] * 2, atol=1e-6)
    np.testing.assert_allclose(conf, [[0.5, 0.5], [0.0, 0.0]], atol=1e-6)


def test_mean_orientation_error_of_known_angles():
    uv = np.stack([straight((50.0, 50.0), np.radians(a), 10, 2.0) for a in (0.0, 30.0, -90.0)])
    assert mean_orientation_error(uv, constant_map(0.0)) == pytest.approx(40.0, abs=1e-3)
    assert np.isnan(mean_orientation_error(uv, constant_map(0.0, conf=0.0)))


# --------------------------------------------------------------------------------------------
# 3D: lift at the samples' depths, hidden strands untouched
# --------------------------------------------------------------------------------------------


def cameras():
    r = camera_rotation(20.0, 5.0, 0.0)
    return [WeakPerspectiveCamera(r, [0, 0, 1000.0], 2.0, CENTRE, CENTRE, SIZE, SIZE),
            PinholeCamera([[900.0, 0, CENTRE], [0, 900.0, CENTRE], [0, 0, 1]], r,
                          [0, 0, 600.0], SIZE, SIZE)]


def strands_3d(camera, count=12, n=20):
    """3D strands whose projections are straight lines across the swirl, at varying depth."""
    rng = np.random.default_rng(4)
    uv = np.stack([straight(rng.uniform(70, 180, 2), rng.uniform(0, 2 * np.pi), n, 2.0)
                   for _ in range(count)])
    depth = camera.t[2] + rng.uniform(-40, 40, (count, 1)) + 10 * np.sin(np.arange(n) / 3.0)
    return camera.unproject(uv, depth).astype(np.float32)


@pytest.mark.parametrize("camera", cameras(), ids=["weak", "pinhole"])
def test_lifting_keeps_every_samples_depth_and_the_deformed_projection(camera):
    points = strands_3d(camera)
    uv, depth = camera.project(points.astype(np.float64))
    result = deform_strands(points, camera, swirl_map(), np.ones(len(points), bool),
                            iterations=20)
    assert result.deformed.all() and result.points.dtype == np.float32
    new_uv, new_depth = camera.project(result.points.astype(np.float64))
    np.testing.assert_allclose(new_depth, depth, atol=2e-3)  # float32 mm at ~1 m
    np.testing.assert_allclose(new_uv, deform_projected(uv, swirl_map(), iterations=20),
                               atol=2e-3)
    assert np.abs(new_uv - uv).max() > 1.0
    np.testing.assert_array_equal(result.points[:, 0], points[:, 0])  # roots exactly kept


@pytest.mark.parametrize("camera", cameras(), ids=["weak", "pinhole"])
def test_hidden_strands_are_untouched_and_flagged(camera):
    points = strands_3d(camera)
    movable = np.arange(len(points)) % 3 != 0
    result = deform_strands(points, camera, swirl_map(), movable, iterations=10)
    np.testing.assert_array_equal(result.deformed, movable)
    np.testing.assert_array_equal(result.points[~movable], points[~movable])
    assert np.abs(result.points[movable] - points[movable]).max() > 0.1


def test_strands_behind_a_pinhole_are_not_deformed():
    camera = cameras()[1]
    points = strands_3d(camera, count=4)
    points[1, 5:, :] = camera.from_camera(np.array([0.0, 0.0, -50.0]))  # behind the camera
    result = deform_strands(points, camera, swirl_map(), np.ones(4, bool), iterations=5)
    np.testing.assert_array_equal(result.deformed, [True, False, True, True])
    np.testing.assert_array_equal(result.points[1], points[1])
    assert np.isfinite(result.points).all()


def test_no_movable_strand_returns_the_input():
    camera = cameras()[0]
    points = strands_3d(camera, count=3)
    result = deform_strands(points, camera, swirl_map(), np.zeros(3, bool))
    assert not result.deformed.any()
    np.testing.assert_array_equal(result.points, points)
    with pytest.raises(ValueError, match="movable"):
        deform_strands(points, camera, swirl_map(), np.zeros(4, bool))
