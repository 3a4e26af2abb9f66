"""Multi-label MRF of the combination (hairgraph.hair.mrf, hairgraph.hair.combine): known
answers against brute force, monotone moves, a known boundary, site and edge counts."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from hairgraph.hair.combine import combine_fields, combined_outputs, fine_energy, label_volume
from hairgraph.hair.grid import Grid
from hairgraph.hair.mrf import (
    BRUTE_FORCE_SAMPLES,
    ExpansionFlows,
    MRFProblem,
    SiteGraph,
    Smoothness,
    alpha_expansion,
    build_sites,
    data_costs,
    grid_edges,
    min_cut,
    solve_binary,
    strand_distance,
)


def random_problem(seed: int, shape=(2, 2, 3), k: int = 3, smooth: Smoothness | None = None):
    """12 sites, 3 labels: fields scattered around one random direction per label (so some
    label pairs are compatible), uniform random data costs in [0, 60]."""
    rng = np.random.default_rng(seed)
    sites = SiteGraph.from_mask(np.ones(shape, dtype=bool))
    n = sites.n_sites
    f = rng.normal(size=(k, 1, 3)) + 0.6 * rng.normal(size=(k, n, 3))
    f /= np.linalg.norm(f, axis=-1, keepdims=True)
    unary = rng.uniform(0.0, 60.0, size=(n, k))
    return MRFProblem(unary, f, sites.edges, smooth or Smoothness())


def brute_force(problem: MRFProblem) -> tuple[float, np.ndarray]:
    """Minimum of Eq. 3 over all K^N labellings, written independently of the module."""
    n, k = problem.unary.shape
    all_l = np.indices((k,) * n).reshape(n, -1).T  # (K^N, N)
    e = problem.unary[np.arange(n), all_l].sum(axis=1)
    sm = problem.smooth
    for p, q in problem.edges:
        dot = problem.fields[:, p] @ problem.fields[:, q].T  # (K, K): F_a(p) . F_b(q)
        if not sm.signed:
            dot = np.abs(dot)
        table = np.where(dot > sm.tau, sm.costs[1], sm.costs[2])
        np.fill_diagonal(table, sm.costs[0])
        e += sm.pair_factor * table[all_l[:, p], all_l[:, q]]
    best = int(np.argmin(e))
    return float(e[best]), all_l[best]


@pytest.mark.parametrize("seed", range(6))
def test_expansion_reaches_brute_force_optimum(seed):
    # α-expansion is local; on this distribution it misses the optimum on 6 of 200 seeds
    # (see alpha_expansion's docstring); seeds 0-5 are not among them.
    problem = random_problem(seed)
    labels, report = alpha_expansion(problem)
    best, _ = brute_force(problem)
    assert report.energy == pytest.approx(best, abs=1e-9)
    assert problem.energy(labels) == pytest.approx(best, abs=1e-9)


@pytest.mark.parametrize(
    "smooth",
    [Smoothness(pair_factor=2.0), Smoothness(signed=False), Smoothness(costs=(0, 20, 60))],
)
def test_expansion_optimum_other_parameters(smooth):
    problem = random_problem(3, smooth=smooth)
    labels, report = alpha_expansion(problem)
    best, _ = brute_force(problem)
    assert problem.energy(labels) == pytest.approx(best, abs=1e-9)


def test_energy_matches_brute_force_definition():
    problem = random_problem(1)
    rng = np.random.default_rng(0)
    for _ in range(5):
        labels = rng.integers(0, 3, problem.n_sites)
        e = problem.unary[np.arange(problem.n_sites), labels].sum()
        for p, q in problem.edges:
            a, b = labels[p], labels[q]
            dot = problem.fields[a, p] @ problem.fields[b, q]
            e += 0.0 if a == b else (5.0 if dot > 0.7 else 100.0)
        assert problem.energy(labels) == pytest.approx(e, rel=1e-12)


@pytest.mark.parametrize("options", [{}, {"fallback": True, "swaps": True}])
def test_energy_never_increases(options):
    for seed in range(4):
        problem = random_problem(seed, shape=(4, 4, 4), k=4)
        start = np.random.default_rng(seed).integers(0, 4, problem.n_sites)
        labels, report = alpha_expansion(problem, labels=start, **options)
        seq = np.array([report.initial_energy, *report.move_energies])
        assert np.all(np.diff(seq) <= 1e-9 * abs(seq[0]))
        assert np.all(np.diff([report.initial_energy, *report.cycle_energies]) <= 1e-6)
        assert report.energy == pytest.approx(problem.energy(labels), rel=1e-12)
        assert report.energy < report.initial_energy
        assert report.moves_accepted >= 1 and report.seconds > 0


def test_two_regions_known_boundary():
    # Two incompatible fields (+x and -x), data favouring label 0 on i < 4 and 1 on i >= 4.
    shape = (8, 3, 3)
    sites = SiteGraph.from_mask(np.ones(shape, dtype=bool))
    n = sites.n_sites
    f = np.zeros((2, n, 3), dtype=np.float32)
    f[0, :, 0] = 1.0
    f[1, :, 0] = -1.0
    left = sites.site_ijk[:, 0] < 4
    unary = np.where(left[:, None], [0.0, 50.0], [50.0, 0.0])
    problem = MRFProblem(unary, f, sites.edges)
    start = np.zeros(n, dtype=np.int64)  # all label 0: expansion must find the boundary
    labels, report = alpha_expansion(problem, labels=start)
    np.testing.assert_array_equal(labels, np.where(left, 0, 1))
    assert report.energy == pytest.approx(9 * 100.0)  # one 3 x 3 cut of cost 100


def binary_brute_force(move) -> float:
    """Minimum over all 2^N x of the truncated move energy, from its tables A, B, C, D."""
    n = move["u0"].size
    xs = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(bool)
    e = np.where(xs, move["u1"], move["u0"]).sum(axis=1)
    for (p, q), tab in zip(move["edges"], move["tables"], strict=True):
        e += tab[xs[:, p].astype(int), xs[:, q].astype(int)]
    return float(e.min())


def truncated_tables(problem: MRFProblem, labels, alpha):
    """The expansion move of ``alpha`` written as per-edge 2x2 tables (independent code)."""
    sm = problem.smooth
    n = problem.n_sites
    tables = []
    for p, q in problem.edges:

        def v(a, b, p=p, q=q):
            if a == b:
                return sm.costs[0]
            dot = problem.fields[a, p] @ problem.fields[b, q]
            return sm.costs[1] if dot > sm.tau else sm.costs[2]

        a, b = labels[p], labels[q]
        A, B, C, D = v(a, b), v(a, alpha), v(alpha, b), 0.0
        tables.append(np.array([[min(A, B + C), B], [C, D]]))
    u0 = problem.unary[np.arange(n), labels]
    u1 = problem.unary[:, alpha]
    return {"u0": u0, "u1": u1, "edges": problem.edges, "tables": tables}


@pytest.mark.parametrize("seed", range(4))
def test_move_graph_min_cut_equals_binary_brute_force(seed):
    problem = random_problem(seed, shape=(2, 2, 3), k=3)
    rng = np.random.default_rng(seed + 10)
    labels = rng.integers(0, 3, problem.n_sites)
    for alpha in range(3):
        move = problem.expansion_move(labels, alpha)
        x, value = move.solve()
        tabs = truncated_tables(problem, labels, alpha)
        best = binary_brute_force(tabs)
        # the decomposition reproduces the tables on every x, and the cut finds their minimum
        for xs in rng.integers(0, 2, (20, problem.n_sites)).astype(bool):
            direct = np.where(xs, tabs["u1"], tabs["u0"]).sum() + sum(
                t[int(xs[p]), int(xs[q])]
                for (p, q), t in zip(problem.edges, tabs["tables"], strict=True)
            )
            assert move.energy(xs) == pytest.approx(direct, abs=1e-9)
        assert move.energy(x) == pytest.approx(best, abs=1e-2)  # capacities rounded at Q=1000
        assert value == pytest.approx(move.energy(x) - move.const, abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_active_move_equals_full_move_up_to_a_constant(seed):
    """The move on the active sites (label != α) is the full expansion move with the sites
    labelled α at x = 0 (they keep α either way), up to a constant; its cut is optimal."""
    problem = random_problem(seed, shape=(2, 3, 3), k=3)
    rng = np.random.default_rng(seed + 20)
    labels = rng.integers(0, 3, problem.n_sites)
    for alpha in range(3):
        full = problem.expansion_move(labels, alpha)
        move, idx = problem.active_expansion_move(labels, alpha)
        np.testing.assert_array_equal(idx, np.flatnonzero(labels != alpha))
        offsets = []
        for xs in rng.integers(0, 2, (20, idx.size)).astype(bool):
            x_full = np.zeros(problem.n_sites, dtype=bool)
            x_full[idx] = xs
            offsets.append(full.energy(x_full) - move.energy(xs))
        np.testing.assert_allclose(offsets, offsets[0], atol=1e-9)
        x, _ = move.solve(scale=1e6)
        xs = ((np.arange(2**idx.size)[:, None] >> np.arange(idx.size)) & 1).astype(bool)
        assert move.energy(x) == pytest.approx(min(move.energy(r) for r in xs), abs=1e-3)


@pytest.mark.parametrize("seed", range(3))
def test_active_move_with_allowed_labels_is_exact_for_a_metric(seed):
    """With disallowed sites fixed (x = 0) and a metric Eq. 5 (costs 0 / 5 / 10: no
    truncation), the active move's energy is Eq. 3 of the moved labelling up to a constant."""
    problem = random_problem(seed, shape=(2, 3, 3), k=3, smooth=Smoothness((0.0, 5.0, 10.0)))
    rng = np.random.default_rng(seed + 30)
    problem.allowed = rng.random((problem.n_sites, 3)) > 0.3
    labels = rng.integers(0, 3, problem.n_sites)
    for alpha in range(3):
        move, idx = problem.active_expansion_move(labels, alpha)
        want = (labels != alpha) & problem.allowed[:, alpha]
        np.testing.assert_array_equal(idx, np.flatnonzero(want))
        offsets = []
        for xs in rng.integers(0, 2, (20, idx.size)).astype(bool):
            new = labels.copy()
            new[idx[xs]] = alpha
            offsets.append(problem.energy(new) - move.energy(xs))
        np.testing.assert_allclose(offsets, offsets[0], atol=1e-9)


def test_allowed_labels_are_respected_and_tol_stops_early():
    problem = random_problem(3, shape=(3, 3, 3), k=4)
    rng = np.random.default_rng(1)
    start = rng.integers(0, 4, problem.n_sites)
    problem.allowed = rng.random((problem.n_sites, 4)) > 0.4
    problem.allowed[np.arange(problem.n_sites), start] = True
    labels, report = alpha_expansion(problem, labels=start)
    assert problem.allowed[np.arange(problem.n_sites), labels].all()
    energies = [report.initial_energy, *report.move_energies]
    assert all(b <= a + 1e-9 for a, b in zip(energies, energies[1:], strict=False))
    _, loose = alpha_expansion(problem, labels=start, tol=1.0)  # any gain below 100 %: stop
    assert loose.cycles == 1 and loose.energy <= loose.initial_energy
    assert loose.moves_tried <= problem.n_labels


def test_skipped_moves_do_not_change_the_result():
    """A move tried on the same labelling is skipped: the last cycle tries fewer than K."""
    problem = random_problem(2, shape=(3, 3, 3), k=4)
    labels, report = alpha_expansion(problem)
    assert report.moves_tried < report.cycles * problem.n_labels
    assert problem.energy(labels) == pytest.approx(report.energy, abs=1e-9)


def test_solve_binary_random_against_enumeration():
    rng = np.random.default_rng(5)
    for _ in range(10):
        n = 10
        u0, u1 = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
        p = rng.integers(0, n, 25)
        q = rng.integers(0, n, 25)
        w = rng.uniform(0, 8, 25) * (p != q)
        x, value = solve_binary(u0, u1, p, q, w, scale=1e6)
        xs = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(bool)
        e = np.where(xs, u1, u0).sum(axis=1) + (w * (xs[:, q] & ~xs[:, p])).sum(axis=1)
        assert value == pytest.approx(e.min(), abs=1e-4)


def test_sites_and_edges_of_a_box():
    occ = np.zeros((1, 14, 15, 16), dtype=bool)
    a, b, c = 4, 5, 6
    occ[0, 5 : 5 + a, 5 : 5 + b, 5 : 5 + c] = True
    plain = build_sites(occ, dilate_vox=0)
    assert plain.n_sites == a * b * c
    assert plain.edges.shape[0] == (a - 1) * b * c + a * (b - 1) * c + a * b * (c - 1)
    # dilation by a Euclidean ball of radius 2: faces +2 layers, edges +1, corners +1
    sites = build_sites(occ, dilate_vox=2)
    want = a * b * c + 4 * (a * b + b * c + c * a) + 4 * (a + b + c) + 8
    assert sites.n_sites == want
    e = sites.edges
    assert np.all(e[:, 0] < e[:, 1])
    assert np.all(np.abs(sites.site_ijk[e[:, 0]] - sites.site_ijk[e[:, 1]]).sum(axis=1) == 1)
    # every 6-adjacent pair of sites is an edge, once
    mask = sites.site_id >= 0
    pairs = sum(
        int((mask[:-1] & mask[1:]).sum())
        for mask in (mask, mask.transpose(1, 0, 2), mask.transpose(2, 1, 0))
    )
    assert e.shape[0] == pairs == len({tuple(r) for r in e.tolist()})
    # the head interior is removed
    head = np.zeros(occ.shape[1:], dtype=bool)
    head[5:9, 5:10, 5:11] = True
    cut = build_sites(occ, head_inside=head, dilate_vox=2)
    assert cut.n_sites == want - a * b * c
    assert (cut.site_id[head] == -1).all()
    np.testing.assert_array_equal(grid_edges(cut.site_id), cut.edges)


def test_data_costs_match_brute_force():
    rng = np.random.default_rng(2)
    strands = [rng.uniform(-20, 20, (100, 3)) for _ in range(3)]
    centres = rng.uniform(-30, 30, (200, 3))
    d = data_costs(strands, centres, d_max=15.0, scale=4.0)
    for k, s in enumerate(strands):
        want = np.linalg.norm(centres[:, None] - s[None], axis=-1).min(axis=1)
        np.testing.assert_allclose(d[:, k], 4.0 * np.minimum(want, 15.0), rtol=1e-12)


def two_label_scene():
    """A 48 x 16 x 16 mm slab at 2 mm: label 0 flows +x with its strand on the left, label 1
    flows -x with its strand on the right."""
    grid = Grid(origin=np.array([1.0, 1.0, 1.0]), spacing=2.0, dims=np.array([32, 16, 16]))
    occ = np.zeros(grid.shape, dtype=bool)
    occ[4:28, 4:12, 4:12] = True
    d0 = np.zeros(grid.shape + (3,), dtype=np.float32)
    d0[..., 0] = 1.0
    t = np.linspace(0, 1, 100)[:, None]
    s0 = np.hstack([10 + 10 * t, np.full_like(t, 16), np.full_like(t, 16)])
    s1 = np.hstack([44 + 10 * t, np.full_like(t, 16), np.full_like(t, 16)])
    return grid, [d0, -d0], [occ, occ.copy()], [s0, s1]


@pytest.mark.parametrize(("factor", "restrict"), [(1, True), (4, True), (4, False)])
def test_combine_fields_two_labels(factor, restrict):
    grid, dirs, occs, strands = two_label_scene()
    res = combine_fields(
        dirs, occs, strands, grid, factor=factor, band_coarse_vox=1.0, restrict_labels=restrict
    )
    r = res.report
    lab = res.labels
    assert lab.dtype == np.int8
    sites = lab >= 0
    assert r["sites"] == int(sites.sum())
    x = grid.axis_coords(0)[:, None, None] * np.ones(grid.shape)
    # E_d is the distance to the strands: label 0 wins left of the midpoint x = 32 mm
    np.testing.assert_array_equal(lab[sites], np.where(x[sites] < 32.0, 0, 1))
    np.testing.assert_array_equal(res.direction[sites][:, 0], np.where(x[sites] < 32, 1, -1))
    assert not res.direction[~sites].any()
    np.testing.assert_array_equal(res.occupancy, occs[0])
    assert r["energy"] <= r["energy_upsampled"] + 1e-6
    sites_graph = build_sites(np.asarray(occs), None, 2.0)
    flat = res.labels[tuple(sites_graph.site_ijk.T)].astype(np.int64)
    full = fine_energy(sites_graph, flat, dirs, strands, grid, Smoothness(), 300.0, 1.0)
    assert r["energy"] == pytest.approx(full, rel=1e-9)  # the off-band + band derivation
    if factor == 4:
        assert 0 < r["band_sites"] < r["sites"]


def test_combined_outputs_gather():
    rng = np.random.default_rng(0)
    shape = (3, 4, 5)
    dirs = rng.normal(size=(3,) + shape + (3,)).astype(np.float32)
    occs = rng.random((3,) + shape) > 0.5
    sites = SiteGraph.from_mask(rng.random(shape) > 0.3)
    labels = rng.integers(0, 3, sites.n_sites)
    vol = label_volume(sites, labels, 3)
    direction, occ = combined_outputs(vol, dirs, occs)
    for (i, j, k), lab in zip(sites.site_ijk, labels, strict=True):
        np.testing.assert_array_equal(direction[i, j, k], dirs[lab, i, j, k])
        assert occ[i, j, k] == occs[lab, i, j, k]
    assert (vol[sites.site_id < 0] == -1).all() and not occ[sites.site_id < 0].any()


# ---------------------------------------------------------------------------------------------
# The compiled paths against straightforward numpy (the same numbers, not merely close)
# ---------------------------------------------------------------------------------------------


def test_strand_distance_equals_kd_tree_exactly():
    rng = np.random.default_rng(7)
    samples = rng.uniform(-50, 50, (100, 3))
    points = rng.uniform(-90, 90, (250_001, 3))  # two threads
    for d_max in (None, 40.0):
        bound = np.inf if d_max is None else d_max
        want, _ = cKDTree(samples).query(points, distance_upper_bound=bound)
        got = strand_distance(samples, points, d_max)
        np.testing.assert_array_equal(got, np.minimum(want, bound))
    many = rng.uniform(-50, 50, (BRUTE_FORCE_SAMPLES + 1, 3))  # the KD-tree branch
    want = np.linalg.norm(points[:300, None] - many[None], axis=-1).min(axis=1)
    np.testing.assert_allclose(strand_distance(many, points[:300]), want, rtol=1e-12)


def test_grid_edges_equal_shifted_comparisons():
    rng = np.random.default_rng(4)
    site_id = np.full((9, 8, 7), -1, dtype=np.int32)
    mask = rng.random(site_id.shape) > 0.4
    site_id[mask] = rng.permutation(int(mask.sum()))  # any numbering, not only C order
    want = []
    for axis in range(3):
        a = np.moveaxis(site_id, axis, 0)
        lo, hi = np.moveaxis(a[:-1], 0, axis), np.moveaxis(a[1:], 0, axis)
        ok = (lo >= 0) & (hi >= 0)
        want.append(np.stack([lo[ok], hi[ok]], axis=1))
    np.testing.assert_array_equal(grid_edges(site_id), np.concatenate(want))


def numpy_active_move(problem: MRFProblem, labels, alpha):
    """The truncated active expansion move, written with numpy gathers and bincounts."""
    active = labels != alpha
    if problem.allowed is not None:
        active &= problem.allowed[:, alpha]
    idx = np.flatnonzero(active)
    sub = np.full(problem.n_sites, -1)
    sub[idx] = np.arange(idx.size)
    p, q = problem.p, problem.q
    sel = active[p] | active[q]
    p, q = p[sel], q[sel]
    a, b = labels[p], labels[q]
    A, B, C = (problem.pair_cost(x, y, p, q) for x, y in ((a, b), (a, alpha), (alpha, b)))
    sp, sq = sub[p], sub[q]
    both, only_p, only_q = (sp >= 0) & (sq >= 0), sq < 0, sp < 0
    m = idx.size
    pu0 = np.bincount(sp[only_p], A[only_p], m) + np.bincount(sq[only_q], A[only_q], m)
    pu1 = np.bincount(sp[only_p], C[only_p], m) + np.bincount(sq[only_q], B[only_q], m)
    A, B, C, sp, sq = A[both], B[both], C[both], sp[both], sq[both]
    A = np.minimum(A, B + C)
    pu1 += np.bincount(sp, C - A, m) - np.bincount(sq, C, m)
    w = B + C - A
    u0 = problem.unary[idx, labels[idx]] + pu0
    u1 = problem.unary[idx, alpha] + pu1
    return u0, u1, sp[w > 0], sq[w > 0], w[w > 0], float(A.sum()), idx


@pytest.mark.parametrize("seed", range(3))
def test_compiled_move_and_energy_equal_numpy(seed):
    problem = random_problem(seed, shape=(6, 7, 8), k=4)
    rng = np.random.default_rng(seed)
    problem.allowed = rng.random((problem.n_sites, 4)) > 0.2
    labels = rng.integers(0, 4, problem.n_sites)
    new = np.where(rng.random(problem.n_sites) > 0.8, rng.integers(0, 4, problem.n_sites), labels)
    for lab in (labels, new):
        want = problem.unary[np.arange(problem.n_sites), lab].sum()
        want += problem.pair_cost(lab[problem.p], lab[problem.q]).sum()
        assert problem.energy(lab) == want  # integer costs: the sums agree exactly
    assert problem.energy_change(labels, new) == pytest.approx(
        problem.energy(new) - problem.energy(labels), abs=1e-9)
    for alpha in range(4):
        move, idx = problem.active_expansion_move(labels, alpha)
        u0, u1, p, q, w, const, want_idx = numpy_active_move(problem, labels, alpha)
        np.testing.assert_array_equal(idx, want_idx)
        for got, want in ((move.u0, u0), (move.u1, u1), (move.p, p), (move.q, q), (move.w, w)):
            np.testing.assert_array_equal(got, want)
        assert move.const == const


def straightforward_expansion(problem: MRFProblem, labels, tol: float = 0.0):
    """α-expansion as §4.4 writes it: the full move graph of every label (numpy), one min cut
    on all sites, accepted when the recomputed Eq. 3 drops; cycles until one accepts nothing
    or gains at most tol |E|."""
    energy = problem.energy(labels)
    while True:
        before, accepted = energy, 0
        for alpha in range(problem.n_labels):
            move = problem.expansion_move(labels, alpha)
            x = min_cut(move.u0, move.u1, move.p, move.q, move.w)
            new = np.where(x, alpha, labels)
            e = problem.unary[np.arange(problem.n_sites), new].sum()
            e += problem.pair_cost(new[problem.p], new[problem.q]).sum()
            if e < energy - 1e-9 * abs(energy):
                labels, energy, accepted = new, e, accepted + 1
        if accepted == 0 or before - energy <= tol * abs(energy):
            return labels, energy


@pytest.mark.parametrize("seed", range(4))
def test_alpha_expansion_equals_straightforward_expansion(seed):
    problem = random_problem(seed, shape=(5, 6, 7), k=4)
    start = np.random.default_rng(seed).integers(0, 4, problem.n_sites)
    labels, report = alpha_expansion(problem, labels=start)
    want, energy = straightforward_expansion(problem, start)
    np.testing.assert_array_equal(labels, want)
    assert report.energy == pytest.approx(energy, rel=1e-12)
    assert set(report.phases) == {"prune", "energy", "move", "maxflow", "accept"}


def three_label_scene():
    """A 2 mm slab of three labels whose fields turn by 60 degrees from label to label (so
    0-1 and 1-2 are compatible, 0-2 not) and strands spread along x."""
    grid = Grid(origin=np.array([1.0, 1.0, 1.0]), spacing=2.0, dims=np.array([40, 14, 12]))
    occ = np.zeros(grid.shape, dtype=bool)
    occ[3:37, 3:11, 3:9] = True
    dirs, strands = [], []
    t = np.linspace(0, 1, 100)[:, None]
    for k in range(3):
        d = np.zeros(grid.shape + (3,), dtype=np.float32)
        d[..., 0], d[..., 1] = np.cos(np.radians(60 * k)), np.sin(np.radians(60 * k))
        dirs.append(d)
        x0 = 12.0 + 24.0 * k
        strands.append(np.hstack([x0 + 8 * t, 10 + 6 * t, np.full_like(t, 12.0)]))
    return grid, dirs, [occ, occ.copy(), occ.copy()], strands


def test_band_and_allowed_labels_match_their_volume_definitions():
    from hairgraph.hair.combine import _allowed_labels, _band, _Level

    grid, dirs, occs, _ = three_label_scene()
    sites = build_sites(np.asarray(occs), None, 2.0)
    coarse = SiteGraph.from_mask(np.ones((10, 4, 3), dtype=bool))
    coarse_labels = np.minimum(coarse.site_ijk[:, 0] // 4, 2).astype(np.int64)
    blocks = sites.site_ijk // 4
    parent = coarse.site_id[tuple(blocks.T)].astype(np.int64)
    level = _Level(coarse, coarse_labels, 4, parent)
    vol = coarse_labels[coarse.site_id]  # every voxel is a coarse site here
    boundary = np.zeros(vol.shape, dtype=bool)
    for axis in range(3):
        a, b = np.moveaxis(vol, axis, 0), np.moveaxis(boundary, axis, 0)
        diff = a[:-1] != a[1:]
        b[:-1] |= diff
        b[1:] |= diff
    want = (ndimage.distance_transform_edt(~boundary) <= 1.5)[tuple(blocks.T)]
    band = _band(level, 1.5)
    np.testing.assert_array_equal(band, want)
    assert 0 < band.sum() < sites.n_sites
    idx = np.flatnonzero(band)
    allowed = _allowed_labels(idx, level, 3, 1.0)
    for lab in range(3):
        near = ndimage.distance_transform_edt(vol != lab) <= 1.0
        np.testing.assert_array_equal(allowed[:, lab], near[tuple(blocks[idx].T)])


def test_fine_energy_equals_the_full_problem_energy():
    """fine_energy (per-site distance, volumes gathered, compiled edge sum) against Eq. 3 of
    the straightforward full 2 mm problem, on all sites and on a mask."""
    grid, dirs, occs, strands = three_label_scene()
    sites = build_sites(np.asarray(occs), None, 2.0)
    centres = grid.index_to_world(sites.site_ijk)
    unary = data_costs(strands, centres, d_max=300.0)
    i, j, k = sites.site_ijk.T
    fields = np.stack([d[i, j, k] for d in dirs])
    problem = MRFProblem(unary, fields, sites.edges, Smoothness())
    rng = np.random.default_rng(0)
    labels = np.minimum(sites.site_ijk[:, 0] // 13, 2).astype(np.int64)
    labels[rng.random(sites.n_sites) > 0.9] = 1
    got = fine_energy(sites, labels, dirs, strands, grid, Smoothness(), 300.0)
    assert got == pytest.approx(problem.energy(labels), rel=1e-12)
    mask = rng.random(sites.n_sites) > 0.3
    keep = mask[sites.edges[:, 0]] & mask[sites.edges[:, 1]]
    part = MRFProblem(unary[mask], fields[:, mask], np.zeros((0, 2)), Smoothness())
    want = part.energy(labels[mask]) + problem.pair_cost(
        labels[problem.p[keep]], labels[problem.q[keep]], problem.p[keep], problem.q[keep]
    ).sum()
    got = fine_energy(sites, labels, dirs, strands, grid, Smoothness(), 300.0, mask=mask)
    assert got == pytest.approx(want, rel=1e-12)


def test_combine_fields_three_labels_result():
    """The coarse-to-fine combination on a three-label slab: each label holds the part of
    the slab nearest its strand, and the reported energy is the fine Eq. 3 of the result."""
    grid, dirs, occs, strands = three_label_scene()
    res = combine_fields(dirs, occs, strands, grid, factor=4, band_coarse_vox=1.5)
    sites = build_sites(np.asarray(occs), None, 2.0)
    labels = res.labels[tuple(sites.site_ijk.T)].astype(np.int64)
    x = grid.index_to_world(sites.site_ijk)[:, 0]
    assert set(np.unique(labels)) == {0, 1, 2}
    np.testing.assert_array_equal(labels[x < 20], 0)
    np.testing.assert_array_equal(labels[x > 64], 2)
    full = fine_energy(sites, labels, dirs, strands, grid, Smoothness(), 300.0)
    assert res.report["energy"] == pytest.approx(full, rel=1e-9)
    assert res.report["energy"] <= res.report["energy_upsampled"] + 1e-6
    assert res.report["band_sites"] > 0
    assert {"sites", "coarse_solve", "band_solve", "energy", "total"} <= set(res.report["seconds"])


@pytest.mark.parametrize("seed", range(3))
def test_warm_started_cuts_equal_fresh_cuts(seed):
    """ExpansionFlows re-solves a label's move from its last max flow; over a sequence of
    unrelated labellings (flows far from the new graph's) every cut is the fresh one."""
    problem = random_problem(seed, shape=(6, 6, 6), k=3)
    rng = np.random.default_rng(seed)
    flows = ExpansionFlows()
    labels = rng.integers(0, 3, problem.n_sites)
    for step in range(12):
        alpha = step % 3
        move, idx = problem.active_expansion_move(labels, alpha)
        x = flows.min_cut(alpha, move, idx, 1000.0)
        np.testing.assert_array_equal(x, min_cut(move.u0, move.u1, move.p, move.q, move.w))
        change = rng.random(problem.n_sites) < (0.5 if step % 4 == 0 else 0.05)
        labels = np.where(change, rng.integers(0, 3, problem.n_sites), labels)
        labels[idx[x]] = alpha


def chain_problem(unary) -> MRFProblem:
    """Sites 0 - 1 - 2 in a row (degrees 1, 2, 1), one field for all labels."""
    unary = np.asarray(unary, dtype=np.float64)
    f = np.tile(np.array([1.0, 0.0, 0.0], np.float32), (unary.shape[1], unary.shape[0], 1))
    return MRFProblem(unary, f, np.array([[0, 1], [1, 2]]))


def test_dominated_labels_known_answer():
    # Eq. 5 costs (0, 5, 100): a site's edges change by at most 100 each when it is relabelled
    eps = 1e-6
    problem = chain_problem([[0.0, 100.0, 100.0 + eps],
                             [10.0, 210.0, 210.0 + eps],
                             [50.0, 0.0, 100.0 - eps]])
    expect = np.array([[True, True, False], [True, True, False], [True, True, True]])
    np.testing.assert_array_equal(problem.undominated(), expect)
    doubled = MRFProblem(problem.unary, problem.fields, problem.edges,
                         Smoothness(pair_factor=2.0))
    assert doubled.undominated().all()  # each edge counts 200 now


def test_minimisers_never_use_dominated_labels():
    # Data costs wide enough (up to 600) that 8-31 % of the pairs are dominated. Over
    # 200 such seeds the pruned α-expansion reaches the brute-force optimum on 187, the
    # unpruned one on 184 (both local; seed 0 is a miss of both).
    for seed in range(1, 7):
        base = random_problem(seed)
        unary = np.random.default_rng(100 + seed).uniform(0.0, 600.0, base.unary.shape)
        problem = MRFProblem(unary, base.fields, base.edges)
        undominated = problem.undominated()
        assert 0.05 < 1 - undominated.mean() < 0.5
        best, best_labels = brute_force(problem)
        assert undominated[np.arange(problem.n_sites), best_labels].all()
        pruned, report = alpha_expansion(problem)
        assert undominated[np.arange(problem.n_sites), pruned].all()
        assert report.phases["prune"] > 0
        _, plain = alpha_expansion(problem, prune=False)
        assert report.energy == pytest.approx(best, abs=1e-9)
        assert plain.energy == pytest.approx(best, abs=1e-9)


def test_pruning_keeps_the_allowed_labels():
    problem = chain_problem([[0.0, 1.0], [0.0, 1.0], [0.0, 1.0]])
    allowed = np.array([[True, False], [True, True], [True, True]])
    restricted = MRFProblem(problem.unary, problem.fields, problem.edges, allowed=allowed)
    np.testing.assert_array_equal(restricted.without_dominated().allowed, allowed)
