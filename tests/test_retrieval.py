"""Example retrieval (ALGORITHMS §3): Eq. 1, the box and sub-sampling bounds, the exact
best-first search against brute force, refinement, pin and the direction-aware variant."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from hairgraph.hair.camera import PinholeCamera, WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.grow import mirror_strands
from hairgraph.hair.retrieval import (
    RetrievalError,
    box_lower_bound,
    directed_tangents,
    project_coarse,
    retrieve,
    stroke_distance,
    subsample_bound,
)

HEAD_R = 90.0  # mm
ORIGINALS, ROOTS, SAMPLES, STEP = 6, 1600, 100, 4  # 12 examples with mirrors, S' = 400


def _roots(count: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """Mirror-symmetric scalp roots on the upper sphere: (count, 3) mm and the mirror map."""
    half = count // 2
    theta = np.arccos(rng.uniform(np.cos(np.radians(70)), 1.0, half))
    phi = rng.uniform(-np.pi / 2, np.pi / 2, half)  # x = sin(theta) cos(phi) >= 0
    r = HEAD_R * np.stack([np.sin(theta) * np.cos(phi), np.cos(theta),
                           np.sin(theta) * np.sin(phi)], axis=1)
    roots = np.concatenate([r, r * [-1, 1, 1]])
    mirror = np.r_[np.arange(half, count), np.arange(half)]
    return roots, mirror


def _style(roots: np.ndarray, samples: int, rng) -> np.ndarray:
    """Smooth strands of one random style: out along the normal, then falling with a
    style-wide sideways drift and wave. (R, samples, 3) float32 mm."""
    n = roots / np.linalg.norm(roots, axis=1, keepdims=True)
    length = rng.uniform(120, 300)
    drift = np.r_[rng.uniform(-0.8, 0.8), -1.0, rng.uniform(-0.6, 0.3)]
    wave, freq, lift = rng.uniform(0, 12), rng.uniform(1, 4), rng.uniform(0.1, 0.6)
    t = np.linspace(0, 1, samples)[None, :, None]
    out = roots[:, None, :] + length * (lift * t * (1 - t) * 2 * n[:, None, :] + t ** 1.5 * drift)
    out[..., 0] += wave * np.sin(freq * 2 * np.pi * t[..., 0] + roots[:, None, 2] / 30)
    return out.astype(np.float32)


class SynthDB:
    """E = 12 examples (6 originals + x-negated mirrors) x 1600 strands x 100 samples, and the
    coarse copy (every 4th strand and sample, plus the tip)."""

    def __init__(self, seed: int = 0, invalid_fraction: float = 0.05):
        rng = np.random.default_rng(seed)
        roots, mirror = _roots(ROOTS, rng)
        full, valid = [], []
        for _ in range(ORIGINALS):
            full.append(_style(roots, SAMPLES, rng))
            valid.append(rng.random(ROOTS) >= invalid_fraction)
        for i in range(ORIGINALS):
            x, v = mirror_strands(full[i], valid[i], mirror)
            full.append(x)
            valid.append(v)
        self.full, self.valid = np.stack(full), np.stack(valid)
        self.root_index = np.arange(0, ROOTS, STEP)
        self.sample_index = np.unique(np.r_[np.arange(0, SAMPLES, STEP), SAMPLES - 1])
        self.coarse = self.full[:, self.root_index][:, :, self.sample_index]
        self.coarse_valid = self.valid[:, self.root_index]

    def strands(self, e: int):
        return self.full[e], self.valid[e]

    def project(self, camera, full=True):
        return project_coarse(camera, self.coarse, self.coarse_valid, root_index=self.root_index,
                              sample_index=self.sample_index,
                              full_strands=self.strands if full else None)


def weak_camera(yaw=0.0, pitch=0.0, roll=0.0, s=2.5):
    return WeakPerspectiveCamera(camera_rotation(yaw, pitch, roll), [0, 0, 1000], s, 320, 260,
                                 640, 520)


def pinhole_camera(yaw=0.0, pitch=0.0, roll=0.0):
    K = [[1300.0, 0.0, 330.0], [0.0, 1250.0, 230.0], [0.0, 0.0, 1.0]]
    return PinholeCamera(K, camera_rotation(yaw, pitch, roll), [10.0, -20.0, 700.0], 640, 480)


CAMERAS = [weak_camera(), weak_camera(30, -10, 5), weak_camera(-60, 20, -10, 3.0),
           pinhole_camera(), pinhole_camera(-25, 15, 5), pinhole_camera(170, 5, 0)]


@pytest.fixture(scope="module")
def db():
    return SynthDB(0)


def _brute_coarse(db, proj, stroke, **kw):
    """Eq. 2 by brute force over every coarse strand: (E,) best D and best coarse strand."""
    e, s = proj.uv.shape[:2]
    d = stroke_distance(stroke, proj.uv.reshape(e * s, -1, 2), proj.valid.reshape(-1), **kw)
    d = d.reshape(e, s)
    return d.min(axis=1), d.argmin(axis=1)


def _brute_full(db, camera, stroke, e, **kw):
    uv = camera.project(db.full[e])[0]
    d = stroke_distance(stroke, uv, db.valid[e], **kw)
    return float(d.min()), int(d.argmin())


def _coarse_db(seed: int, camera, indexes: bool = False):
    """A SynthDB (10 % of its strands invalid) and its coarse copy projected with ``camera``
    (no full-resolution strands), with the editor's stroke indexes if ``indexes``."""
    sdb = SynthDB(seed, invalid_fraction=0.1)
    proj = sdb.project(camera, full=False)
    if indexes:
        proj.add_stroke_indexes()
    return sdb, proj


def _random_stroke(rng, proj, m=32):
    """A noisy copy of part of a random projected coarse strand, resampled to m points."""
    e = rng.integers(proj.uv.shape[0])
    s = rng.choice(np.flatnonzero(proj.valid[e]))
    p = proj.uv[e, s].astype(np.float64)
    a = rng.integers(0, len(p) // 2)
    t = np.linspace(a, len(p) - 1, m)
    stroke = np.stack([np.interp(t, np.arange(len(p)), p[:, k]) for k in range(2)], axis=1)
    stroke += np.cumsum(rng.normal(0, 1.5, stroke.shape), axis=0) + rng.normal(0, 8, 2)
    return stroke.astype(np.float32)


# ----------------------------------------------------------------------------------------------
# Eq. 1
# ----------------------------------------------------------------------------------------------


def test_stroke_distance_matches_definition():
    rng = np.random.default_rng(3)
    u = rng.uniform(0, 100, (7, 2))
    s = rng.uniform(0, 100, (30, 9, 2))
    want = np.linalg.norm(u[None, :, None, :] - s[:, None, :, :], axis=-1).min(axis=2).sum(1)
    for chunk in (1, 4, 4096):
        np.testing.assert_allclose(stroke_distance(u, s, chunk=chunk), want, rtol=1e-5)
    valid = np.ones(30, bool)
    valid[[2, 5]] = False
    s[7, 3] = np.nan
    d = stroke_distance(u, s, valid)
    assert np.isinf(d[[2, 5, 7]]).all() and np.isfinite(np.delete(d, [2, 5, 7])).all()


def test_stroke_distance_is_asymmetric_and_ignores_overshoot():
    u = np.stack([np.arange(10.0), np.zeros(10)], axis=1)
    longer = np.stack([np.arange(40.0), np.zeros(40)], axis=1)
    assert stroke_distance(u, longer[None])[0] == 0.0
    assert stroke_distance(longer, u[None])[0] > 0.0


def test_bad_inputs_are_retrieval_errors(db):
    with pytest.raises(RetrievalError):
        stroke_distance(np.zeros((3, 3)), np.zeros((2, 4, 2)))
    with pytest.raises(RetrievalError):
        stroke_distance(np.full((3, 2), np.nan), np.zeros((2, 4, 2)))
    proj = db.project(weak_camera())
    with pytest.raises(RetrievalError, match="pin"):
        retrieve(np.zeros((4, 2)), proj, pin=12)
    with pytest.raises(RetrievalError):
        project_coarse(weak_camera(), np.zeros((2, 3, 4)), np.ones((2, 3), bool))


# ----------------------------------------------------------------------------------------------
# Bounds
# ----------------------------------------------------------------------------------------------


_coord = hst.floats(-500, 500, allow_nan=False, width=32)


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 40), n=hst.integers(1, 30),
       offset=_coord, spread=hst.floats(0.01, 300))
def test_lower_bounds_never_exceed_distances(seed, m, n, offset, spread):
    rng = np.random.default_rng(seed)
    u = (offset + spread * rng.normal(size=(m, 2))).astype(np.float32)
    s = np.cumsum(spread * 0.3 * rng.normal(size=(50, n, 2)), axis=1).astype(np.float32)
    s += rng.uniform(-spread, spread, (50, 1, 2)).astype(np.float32) + np.float32(offset)
    lo, hi = s.min(axis=1), s.max(axis=1)
    assert np.all(box_lower_bound(u, lo, hi) <= stroke_distance(u, s))
    lb = box_lower_bound(u, lo, hi, roots=s[:, 0])
    assert np.all(lb <= stroke_distance(u, s, direction=True))


@settings(max_examples=40, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 40), step=hst.integers(1, 7))
def test_subsample_bound_brackets_the_full_distance(seed, m, step):
    rng = np.random.default_rng(seed)
    full = np.cumsum(rng.normal(0, 5, (40, 30, 2)), axis=1).astype(np.float32)
    keep = np.unique(np.r_[np.arange(0, 30, step), 29])
    kept = full[:, keep]
    u = rng.normal(0, 40, (m, 2)).astype(np.float32)
    h = subsample_bound(full, kept)
    d_full, d_kept = stroke_distance(u, full), stroke_distance(u, kept)
    assert np.all(d_kept - m * h <= d_full + 1e-3)
    assert np.all(d_full <= d_kept + 1e-6)
    assert np.all(h >= 0) and (keep.size < 30 or np.all(h == 0))


def test_projected_subsample_bound(db):
    proj = db.project(weak_camera(20, 5, 0))
    h = proj.subsample_bound(3)
    assert h.shape == (ROOTS // STEP,)
    ok = np.isfinite(h)
    assert ok.sum() == proj.valid[3].sum() and np.all(h[ok] > 0) and np.all(h[ok] < 50)
    u = _random_stroke(np.random.default_rng(1), proj)
    full = proj.full_set(3).uv[db.root_index]
    d_full = stroke_distance(u, full, proj.valid[3])
    d_coarse = stroke_distance(u, proj.uv[3], proj.valid[3])
    assert np.all(d_coarse[ok] - len(u) * h[ok] <= d_full[ok])


# ----------------------------------------------------------------------------------------------
# Known answers: the stroke is a projected database strand
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("cam", range(len(CAMERAS)))
def test_projected_strand_comes_back(db, cam):
    camera = CAMERAS[cam]
    proj = db.project(camera)
    rng = np.random.default_rng(100 + cam)
    examples = [cam % 6, 6 + (cam + 2) % 6, rng.integers(12), 6 + rng.integers(6)]
    for e in examples:  # originals and mirrors
        r = int(rng.choice(np.flatnonzero(db.valid[e])))
        uv = camera.project(db.full[e, r])[0]
        a = int(rng.integers(0, 40))
        stroke = uv[np.round(np.linspace(a, SAMPLES - 1, 32)).astype(int)]
        res = retrieve(stroke, proj)
        assert (res.example, res.strand) == (e, r), (cam, e, r, res)
        assert res.level == "full" and res.mean_distance < 1e-2
        assert res.candidates and all(c.distance >= res.distance for c in res.candidates)


def test_mirrored_copy_is_told_apart(db):
    """A strand of a mirrored example (x-negated, roots permuted) matches the mirror, not
    its original."""
    camera = weak_camera(10, 0, 0)
    proj = db.project(camera)
    r = int(np.flatnonzero(db.valid[7] & (db.full[7, :, 0, 0] > 20))[0])
    stroke = camera.project(db.full[7, r])[0][::3]
    res = retrieve(stroke, proj)
    assert (res.example, res.strand) == (7, r)
    assert res.mean_distance < 1e-2


# ----------------------------------------------------------------------------------------------
# Exactness: search == brute force
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_search_equals_brute_force(seed):
    sdb = SynthDB(10 + seed, invalid_fraction=0.2)
    camera = CAMERAS[seed]
    proj = sdb.project(camera)
    rng = np.random.default_rng(seed)
    for k in range(5):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(8, 40)))
        direction = k == 4
        best, arg = _brute_coarse(sdb, proj, stroke, direction=direction)
        res = retrieve(stroke, proj, keep=5, refine=0, direction=direction)
        order = np.lexsort((np.arange(12), best))[:5]
        got = [(res.example, res.strand, res.distance)]
        got += [(c.example, c.strand, c.distance) for c in res.candidates]
        want = [(int(e), int(sdb.root_index[arg[e]]), float(best[e])) for e in order]
        assert got == want
        assert res.evaluated < proj.valid.sum()  # the bounds pruned something

        res = retrieve(stroke, proj, keep=5, refine=3, direction=direction)
        full = sorted((_brute_full(sdb, camera, stroke, int(e), direction=direction), int(e))
                      for e in order[:3])
        got = [(res.example, res.strand, res.distance)]
        got += [(c.example, c.strand, c.distance) for c in res.candidates[:2]]
        assert got == [(e, s, d) for (d, s), e in full]
        assert [c.level for c in res.candidates] == ["full"] * 2 + ["coarse"] * 2


def test_search_handles_empty_examples_and_small_keep():
    sdb = SynthDB(5)
    sdb.coarse_valid[[2, 9]] = False
    camera = CAMERAS[1]
    proj = sdb.project(camera, full=False)
    stroke = _random_stroke(np.random.default_rng(0), proj)
    res = retrieve(stroke, proj, keep=12, refine=2)
    assert res.level == "coarse" and len(res.candidates) == 9
    assert {2, 9}.isdisjoint([res.example] + [c.example for c in res.candidates])
    best, _ = _brute_coarse(sdb, proj, stroke)
    assert res.distance == best.min()


# ----------------------------------------------------------------------------------------------
# Pin and direction
# ----------------------------------------------------------------------------------------------


def test_pin_forces_the_example(db):
    camera = CAMERAS[2]
    proj = db.project(camera)
    rng = np.random.default_rng(7)
    stroke = _random_stroke(rng, proj)
    free = retrieve(stroke, proj)
    for pin in {(free.example + 1) % 12, (free.example + 5) % 12, free.example}:
        res = retrieve(stroke, proj, pin=pin)
        d, s = _brute_full(db, camera, stroke, pin)
        assert (res.example, res.strand, res.distance) == (pin, s, d)
        assert res.candidates == ()
        coarse = retrieve(stroke, proj, pin=pin, refine=0)
        best, arg = _brute_coarse(db, proj, stroke)
        assert (coarse.example, coarse.strand) == (pin, int(db.root_index[arg[pin]]))


def test_direction_prefers_root_to_tip():
    t = np.linspace(0, 1, 25)
    strand = np.stack([100 + 200 * t, 50 + 80 * np.sin(2 * t)], axis=1).astype(np.float32)
    pair = np.stack([strand[::-1], strand])  # tip -> root, root -> tip
    stroke = strand[::2] + np.float32(1.0)
    plain = stroke_distance(stroke, pair)
    assert plain[0] == plain[1]
    d = stroke_distance(stroke, pair, direction=True)
    assert d[1] < d[0]
    assert d[1] - plain[1] < 0.1 * (d[0] - plain[0])  # tangents agree: mostly the root term

    # Through retrieve: two examples holding the reversed and the forward strand, drawn in 3D
    # on the z = 0 plane of a frontal orthographic camera.
    camera = WeakPerspectiveCamera(camera_rotation(0, 0, 0), [0, 0, 1000], 1.0, 0, 0, 640, 480)
    xyz = np.concatenate([pair * [1, -1], np.zeros((2, 25, 1))], axis=2).astype(np.float32)
    proj = project_coarse(camera, xyz[:, None], np.ones((2, 1), bool))
    assert retrieve(stroke, proj).example == 0  # a tie: the lower example index
    res = retrieve(stroke, proj, direction=True)
    assert res.example == 1 and res.candidates[0].example == 0


def test_directed_tangents():
    p = np.array([[0, 0], [1, 0], [1, 0], [1, 2]], np.float32)
    t = directed_tangents(p)
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1, rtol=1e-6)
    assert t[0, 0] == 1 and t[-1, 1] == 1
    assert np.all(directed_tangents(np.zeros((3, 2))) == 0)


# ----------------------------------------------------------------------------------------------
# Sample bound (the grid of projected samples)
# ----------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 40), n=hst.integers(1, 30),
       offset=_coord, spread=hst.floats(0.01, 300), rad=hst.floats(0.0, 400))
def test_sample_bound_never_exceeds_distances(seed, m, n, offset, spread, rad):
    from hairgraph.hair import retrieval as rt

    rng = np.random.default_rng(seed)
    u = (offset + spread * rng.normal(size=(m, 2))).astype(np.float32)
    s = np.cumsum(spread * 0.3 * rng.normal(size=(50, n, 2)), axis=1).astype(np.float32)
    s += rng.uniform(-spread, spread, (50, 1, 2)).astype(np.float32) + np.float32(offset)
    ok = rng.random(50) >= 0.1
    grid = rt._Grid.build(s, ok)
    st = rt._as_stroke(u, False, 0.0, 0.0)
    d = stroke_distance(u, s, ok)
    touched, lb = rt._sample_bound(st, grid, np.ones(50, dtype=bool), rad)
    assert np.all(ok[touched])
    assert np.all(lb * rt._LB_SHRINK - 1e-6 * m * rad <= d[touched])
    rest = np.setdiff1d(np.flatnonzero(ok), touched)
    assert np.all(d[rest] >= m * np.float32(rad) * rt._LB_SHRINK)  # untouched: D >= m R
    near = np.all(np.min(np.linalg.norm(u[:, None, None] - s[None], axis=-1), axis=2)
                  < 0.99 * rad, axis=0)  # every stroke point within R: the bound is exact
    both = np.intersect1d(touched, np.flatnonzero(near & ok))
    np.testing.assert_allclose(lb[np.searchsorted(touched, both)], d[both], rtol=1e-5)


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 60), n=hst.integers(1, 40),
       spread=hst.floats(0.01, 300), rad=hst.floats(0.0, 400))
def test_grouped_sample_bound_equals_point_by_point(seed, m, n, spread, rad):
    """The sample bound over stroke points GROUP at a time gives the same touched strands and
    sums, bit for bit, as point by point."""
    from hairgraph.hair import retrieval as rt
    from hairgraph.hair.retrieval_kernels import (
        GROUP,
        sample_bound_group_sums,
        sample_bound_sums,
    )

    rng = np.random.default_rng(seed)
    u = np.cumsum(spread * 0.1 * rng.normal(size=(m, 2)), axis=0).astype(np.float32)
    s = np.cumsum(spread * 0.3 * rng.normal(size=(60, n, 2)), axis=1).astype(np.float32)
    s += rng.uniform(-spread, spread, (60, 1, 2)).astype(np.float32)
    ok = rng.random(60) >= 0.1
    grid = rt._Grid.build(s, ok)
    rad32 = np.float32(rad)
    r = float(rad32) * (1 + 1e-4) + 1e-3
    runs = [x.astype(np.int64) for x in grid.runs(u.astype(np.float64), r)]
    groups = [x.astype(np.int64) for x in grid.group_runs(u.astype(np.float64), r, GROUP)]
    every = np.ones(60, dtype=bool)
    t1, lb1 = sample_bound_sums(grid.x, grid.y, grid.strand, *runs, u, rad32, every)
    t2, lb2 = sample_bound_group_sums(grid.x, grid.y, grid.strand, *groups, u, rad32, every)
    np.testing.assert_array_equal(t1, t2)
    np.testing.assert_array_equal(lb1, lb2)
    # Strands not alive are skipped; the others' sums do not change.
    alive = rng.random(60) < 0.5
    for kernel, r in ((sample_bound_sums, runs), (sample_bound_group_sums, groups)):
        t3, lb3 = kernel(grid.x, grid.y, grid.strand, *r, u, rad32, alive)
        np.testing.assert_array_equal(t3, t1 & alive)
        np.testing.assert_array_equal(lb3[alive], lb1[alive])
        assert not lb3[~alive].any()


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 40), n=hst.integers(1, 40),
       spread=hst.floats(0.01, 300), stop=hst.floats(0.0, 2.0))
def test_eq1_kernel_equals_the_general_kernel(seed, m, n, spread, stop):
    """Eq. 1's blocked kernel gives the general kernel's distances bit for bit, and stops the
    same strands (inf) at the same thresholds."""
    from hairgraph.hair import retrieval as rt
    from hairgraph.hair.retrieval_kernels import strand_distances, strand_distances_eq1

    rng = np.random.default_rng(seed)
    u = (spread * rng.normal(size=(m, 2))).astype(np.float32)
    s = np.cumsum(spread * 0.3 * rng.normal(size=(40, n, 2)), axis=1).astype(np.float32)
    sel = rng.permutation(40)[:30].astype(np.int64)
    st = rt._as_stroke(u, False, 0.0, 0.0)
    d = stroke_distance(u, s)[sel]
    thr = np.where(rng.random(30) < 0.2, np.inf, stop * d)
    first = len(rt._lb_points(m))
    want = strand_distances(u, s, sel, st.order, first, np.zeros(30), thr,
                            np.zeros((0, 2), np.float32), np.zeros((0, 1, 2), np.float32),
                            np.float32(0.0))
    got = strand_distances_eq1(u, s, sel, st.order, first, thr)
    np.testing.assert_array_equal(got, want)
    assert np.all(got[np.isfinite(got)] == d[np.isfinite(got)])
    assert np.all(np.isfinite(got[d <= thr]))  # a strand within its threshold is finished


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 60), count=hst.integers(1, 45),
       offset=_coord, spread=hst.floats(0.01, 300), stop=hst.floats(0.0, 2.0))
def test_box_bound_kernel_sums_every_point_and_stops_at_the_threshold(seed, m, count, offset,
                                                                      spread, stop):
    """box_bound_sums is the box bound over all m stroke points (numpy's sum to float
    rounding), never above a strand's D; a strand whose bound passes its threshold gets inf
    (the others their bound, bit for bit), and a negative threshold skips the strand."""
    from hairgraph.hair import retrieval as rt
    from hairgraph.hair.retrieval_kernels import box_bound_sums

    rng = np.random.default_rng(seed)
    u = (offset + spread * rng.normal(size=(m, 2))).astype(np.float32)
    s = np.cumsum(spread * 0.3 * rng.normal(size=(count, 12, 2)), axis=1).astype(np.float32)
    s += rng.uniform(-spread, spread, (count, 1, 2)).astype(np.float32) + np.float32(offset)
    lo, hi = s.min(axis=1), s.max(axis=1)
    cols = tuple(np.ascontiguousarray(c) for c in (lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
    order = rt._as_stroke(u, False, 0.0, 0.0).order
    every = box_bound_sums(u, order, *cols, np.full(count, np.inf))
    np.testing.assert_allclose(every, rt._lb_sum(u, *cols), rtol=1e-5, atol=1e-3)
    assert np.all(every <= stroke_distance(u, s) * (1 + 1e-12))
    thr = np.where(rng.random(count) < 0.2, -1.0, stop * every)
    got = box_bound_sums(u, order, *cols, thr)
    over = every * (1 - 1e-5) > thr
    assert np.all(np.isinf(got[over]))
    np.testing.assert_array_equal(got[~over], every[~over])


def test_bundles_hold_each_valid_strand_once_in_their_groups_box(db):
    """Each valid strand is in one bundle of its own group, inside the bundle's box; bundles
    of strands sorted by their boxes are tighter than bundles of consecutive strands."""
    from hairgraph.hair import retrieval as rt

    proj = db.project(CAMERAS[1], full=False)
    proj.add_stroke_indexes()
    sset = proj.coarse_set()
    b = sset.bundles
    assert b.strands.shape[1] == rt.BUNDLE
    members = b.strands[b.strands >= 0]
    np.testing.assert_array_equal(np.sort(members), np.flatnonzero(sset.valid))
    rows, _ = np.nonzero(b.strands >= 0)
    np.testing.assert_array_equal(members // sset.block, b.group[rows])
    lox, loy, hix, hiy = sset.cols
    assert np.all(b.cols[0][rows] <= lox[members]) and np.all(b.cols[1][rows] <= loy[members])
    assert np.all(b.cols[2][rows] >= hix[members]) and np.all(b.cols[3][rows] >= hiy[members])

    def area(strands):
        ok = strands >= 0
        x0 = np.where(ok, lox[np.maximum(strands, 0)], np.inf).min(axis=1)
        x1 = np.where(ok, hix[np.maximum(strands, 0)], -np.inf).max(axis=1)
        y0 = np.where(ok, loy[np.maximum(strands, 0)], np.inf).min(axis=1)
        y1 = np.where(ok, hiy[np.maximum(strands, 0)], -np.inf).max(axis=1)
        return float(np.mean((x1 - x0) * (y1 - y0)))

    consecutive = np.flatnonzero(sset.valid)
    consecutive = consecutive[: len(consecutive) // rt.BUNDLE * rt.BUNDLE]
    assert area(b.strands) < 0.7 * area(consecutive.reshape(-1, rt.BUNDLE))


@pytest.mark.parametrize("then", ["box", "grid"])
@pytest.mark.parametrize("keep", [3, 12])
def test_coarse_box_bound_path_gives_the_brute_force_result(keep, then, monkeypatch):
    """The coarse pass through the bundles' pilot and then the box bound over every stroke
    point (the path of long strokes), or the sample bound when the pilot has brought its
    pairs down, ranks as brute force does, for near and far strokes and the direction-aware
    variant, and its distances up to per-example limits are exact."""
    from hairgraph.hair import retrieval as rt

    answers = []  # _box_is_cheaper: yes before the bundles' pilot; after it, per ``then``
    monkeypatch.setattr(rt, "_box_is_cheaper", lambda *a: answers.append(
        len(answers) % 2 == 0 or then == "box") or answers[-1])
    calls, real = [], rt._box_search
    monkeypatch.setattr(rt, "_box_search", lambda *a: calls.append(1) or real(*a))
    pilots, real_pilot = [], rt._pilot
    monkeypatch.setattr(rt, "_pilot", lambda *a: pilots.append(1) or real_pilot(*a))
    grids, real_grid = [], rt._grid_candidates
    monkeypatch.setattr(rt, "_grid_candidates", lambda *a: grids.append(1) or real_grid(*a))
    sdb, proj = _coarse_db(50, CAMERAS[2], indexes=True)
    rng = np.random.default_rng(9)
    for k in range(4):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(4, 70)))
        stroke = stroke + (np.array([35.0, 10.0]) if k == 1 else 0.0)
        direction = k == 3
        best, arg = _brute_coarse(sdb, proj, stroke, direction=direction)
        res = retrieve(stroke, proj, keep=keep, refine=0, direction=direction)
        got = [(res.example, res.strand, res.distance)]
        got += [(c.example, c.strand, c.distance) for c in res.candidates]
        want = [(int(e), int(sdb.root_index[arg[e]]), float(best[e]))
                for e in np.lexsort((np.arange(12), best))[:keep]]
        assert got == want, k
        limit = best * rng.choice([0.5, 1.0, 2.0], size=12)
        limit[4] = -np.inf
        got = rt.coarse_distances(stroke, proj, limit, direction=direction)
        np.testing.assert_array_equal(got, np.where(best <= limit, best, np.inf))
    assert bool(calls) == (then == "box") and bool(grids) == (then == "grid")
    assert not pilots and answers


@pytest.mark.parametrize("indexes", [False, True])
@pytest.mark.parametrize("seeds", [0, 3])
def test_search_is_exact_whatever_its_seeds(indexes, seeds, monkeypatch):
    """Seeds only lower the starting threshold: with a few seeds or none (some examples, or
    all, then start without a finite best, and the threshold is infinite: no pilot and no
    sample bound has a radius to take) the ranking and every example's distance are still
    the brute-force ones, with or without the editor's stroke indexes."""
    from hairgraph.hair import retrieval as rt

    monkeypatch.setattr(rt, "_seeds", lambda st, sset, extra, *a, **k: np.flatnonzero(
        sset.valid)[:seeds])
    sdb, proj = _coarse_db(60, CAMERAS[1], indexes)
    rng = np.random.default_rng(4)
    for k in range(4):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(4, 70)))
        best, arg = _brute_coarse(sdb, proj, stroke)
        np.testing.assert_array_equal(rt.coarse_distances(stroke, proj), best)
        res = retrieve(stroke, proj, keep=4, refine=0)
        got = [(res.example, res.strand, res.distance)]
        got += [(c.example, c.strand, c.distance) for c in res.candidates]
        assert got == [(int(e), int(sdb.root_index[arg[e]]), float(best[e]))
                       for e in np.lexsort((np.arange(12), best))[:4]], k


def test_editor_seeds_take_each_groups_nearest_root_only_when_every_group_is_kept(
        db, monkeypatch):
    """With the root tree (the editor's coarse pass) a ranking of a few examples seeds from
    the tree alone (no pass over every root); every example's distance (NearestExample's)
    still seeds each example from its nearest root; both as brute force."""
    from hairgraph.hair import retrieval as rt

    passes, real = [], rt.root_distances
    monkeypatch.setattr(rt, "root_distances", lambda *a: passes.append(1) or real(*a))
    proj = db.project(CAMERAS[0], full=False)
    proj.add_stroke_indexes()
    stroke = _random_stroke(np.random.default_rng(8), proj, m=30)
    best, arg = _brute_coarse(db, proj, stroke)
    res = retrieve(stroke, proj, keep=3, refine=0)
    assert not passes
    assert (res.example, res.distance) == (int(np.argmin(best)), float(best.min()))
    np.testing.assert_array_equal(rt.coarse_distances(stroke, proj), best)
    assert passes


def test_root_distances_and_each_groups_nearest_root():
    from hairgraph.hair.retrieval import _RootTree
    from hairgraph.hair.retrieval_kernels import root_distances

    rng = np.random.default_rng(3)
    roots = rng.integers(0, 20, (5 * 40, 2)).astype(np.float32)  # integer grid: many ties
    valid = rng.random(200) < 0.7
    valid[80:120] = False  # a group with no valid strand
    d, per_group = root_distances(roots, valid, 7.0, 9.0, 40)
    want = np.where(valid, ((roots - [7, 9]) ** 2).sum(axis=1), np.inf).astype(np.float32)
    np.testing.assert_array_equal(d, want)
    np.testing.assert_array_equal(per_group, np.argmin(want.reshape(5, 40), axis=1)
                                  + 40 * np.arange(5))
    near = _RootTree.build(roots, valid).nearest(np.array([7.0, 9.0]), 10)
    assert len(near) == 10 and valid[near].all()
    assert want[near].max() <= np.sort(want)[9]  # the 10 nearest, whichever of tied ones


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), m=hst.integers(1, 50), spread=hst.floats(0.5, 400),
       rad=hst.floats(1e-3, 300))
def test_disc_runs_hold_every_sample_within_the_radius_and_no_far_cell(seed, m, spread, rad):
    """A point's runs (the cells under its disc's chords) hold every sample within the radius
    of it, and span no cell farther than the radius from it (edge cells, which reach to
    infinity, aside)."""
    from hairgraph.hair import retrieval as rt

    rng = np.random.default_rng(seed)
    s = rng.uniform(-spread, spread, (80, 12, 2)).astype(np.float32)
    grid = rt._Grid.build(s, np.ones(80, dtype=bool))
    u = rng.uniform(-1.5 * spread, 1.5 * spread, (m, 2))
    rows, c0, c1, pt = grid._chords(u, rad)
    start, length, point = grid.runs(u, rad)
    np.testing.assert_array_equal(point, pt)
    assert np.all(np.diff(pt) >= 0) and np.all(c0 <= c1)
    xy = np.stack([grid.x, grid.y], axis=1).astype(np.float64)
    for i in range(m):
        held = np.zeros(len(xy), dtype=bool)
        for a, n in zip(start[point == i], length[point == i], strict=True):
            held[a:a + n] = True
        near = np.sum((xy - u[i]) ** 2, axis=1) < rad * rad
        assert held[near].all()
    inner = (rows > 0) & (rows < grid.rows - 1)
    cell_lo = grid.y0 + rows * grid.cell
    gap_y = np.maximum(np.maximum(cell_lo - u[pt, 1], u[pt, 1] - cell_lo - grid.cell), 0)
    assert np.all(gap_y[inner] <= rad * (1 + 1e-9))
    for c in (c0, c1):
        inner_c = inner & (c > 0) & (c < grid.cols - 1)
        x_lo = grid.x0 + c * grid.cell
        gap_x = np.maximum(np.maximum(x_lo - u[pt, 0], u[pt, 0] - x_lo - grid.cell), 0)
        assert np.all((gap_x ** 2 + gap_y ** 2)[inner_c] <= (rad * (1 + 1e-9)) ** 2)


def test_unique_and_in_sorted_agree_with_numpy():
    from hairgraph.hair.retrieval import _in_sorted, _unique

    rng = np.random.default_rng(6)
    for n in (0, 1, 7, 300, 5000):
        a = rng.integers(0, max(1, n // 3), n)
        np.testing.assert_array_equal(_unique(a), np.unique(a))
        b = _unique(rng.integers(0, max(1, n // 3), n // 2))
        q = rng.permutation(_unique(a))
        np.testing.assert_array_equal(_in_sorted(q, b), q[np.isin(q, b)])


def test_update_bests_keeps_each_groups_lexicographic_minimum():
    """Each group keeps its smallest D, the lowest strand index on ties, whatever the order
    the strands come in; stopped strands (inf, NaN) change nothing."""
    from hairgraph.hair.retrieval_kernels import update_bests

    rng = np.random.default_rng(2)
    block, groups = 7, 5
    best, arg = np.full(groups, np.inf), np.full(groups, groups * block, dtype=np.int64)
    seen = []
    for _ in range(6):
        idx = rng.integers(0, groups * block, 9).astype(np.int64)
        d = rng.integers(0, 4, 9).astype(np.float64)  # few values: many ties
        d[rng.random(9) < 0.3] = np.inf
        d[0] = np.nan
        update_bests(best, arg, idx, d, block)
        seen += [(i // block, v, i) for i, v in zip(idx, d, strict=True) if np.isfinite(v)]
        for g in range(groups):
            mine = sorted((v, i) for h, v, i in seen if h == g)
            assert (best[g], arg[g]) == (mine[0] if mine else (np.inf, groups * block))


@pytest.mark.parametrize("seed", [4, 5])
def test_sample_and_box_bounds_give_the_brute_force_result(seed):
    sdb = SynthDB(20 + seed, invalid_fraction=0.1)
    camera = CAMERAS[seed]
    proj = sdb.project(camera, full=False)
    rng = np.random.default_rng(seed)
    for k in range(4):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(4, 60)))
        direction = k == 3
        best, arg = _brute_coarse(sdb, proj, stroke, direction=direction)
        want = [(int(e), int(sdb.root_index[arg[e]]), float(best[e]))
                for e in np.lexsort((np.arange(12), best))[:6]]
        for sample_bound, example_bound in ((True, False), (False, False), (True, True)):
            if example_bound:
                proj.add_stroke_indexes()
                assert proj.coarse_set().root_tree is not None  # the seeds from the tree
            res = retrieve(stroke, proj, keep=6, direction=direction, sample_bound=sample_bound)
            got = [(res.example, res.strand, res.distance)]
            got += [(c.example, c.strand, c.distance) for c in res.candidates]
            assert got == want, (k, sample_bound, example_bound)
        proj.coarse_set().bound = proj.coarse_set().root_tree = None


def test_example_bound_rules_out_far_examples_without_changing_the_result(db):
    """A stroke drawn 40 px beside the hair: the example bound rules out examples before any
    of their samples is read, and the ranking (examples, strands, D) is the brute-force one,
    the same as without the bound."""
    from hairgraph.hair import retrieval as rt

    camera = CAMERAS[3]
    proj = db.project(camera, full=False)
    rng = np.random.default_rng(11)
    stroke = _random_stroke(rng, proj, m=40) + np.array([40.0, 0.0])
    sset = proj.coarse_set()
    assert sset.bound is None  # a cook's projection does without
    without = retrieve(stroke, proj, keep=5, refine=0)
    proj.add_stroke_indexes()
    assert sset.bound is not None
    st = rt._as_stroke(stroke, False, 0.0, 0.0)
    best, arg = _brute_coarse(db, proj, stroke)
    lb = sset.bound.lower_bounds(st.uv)
    assert np.all(lb <= best)
    fifth = np.sort(best)[4]
    assert np.count_nonzero(lb > fifth) >= 1  # some examples cannot be among the 5 best
    want = [(int(e), int(db.root_index[arg[e]]), float(best[e]))
            for e in np.lexsort((np.arange(len(best)), best))[:5]]
    with_bound = retrieve(stroke, proj, keep=5, refine=0)
    for res in (with_bound, without):
        got = [(res.example, res.strand, res.distance)]
        got += [(c.example, c.strand, c.distance) for c in res.candidates]
        assert got == want


def test_chunked_sample_bound_equals_the_one_grid_and_brute_force(db, monkeypatch):
    """The examples' samples in chunks of 2 examples (6 grids), taken for every sample bound:
    the same touched strands and sums as the one grid, and the brute-force ranking."""
    from hairgraph.hair import retrieval as rt

    monkeypatch.setattr(rt, "_CHUNK_STRANDS", 800)
    monkeypatch.setattr(rt, "_CHUNK_PAIRS", 0)
    proj = db.project(CAMERAS[1], full=False)
    proj.add_stroke_indexes()
    sset = proj.coarse_set()
    assert len(sset.chunks.grids) == 6
    calls, chunked_bound = [], sset.chunks.sample_bound
    rng = np.random.default_rng(5)
    for k in range(5):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(8, 50)))
        stroke = stroke + (np.array([30.0, -20.0]) if k % 2 else 0.0)
        st = rt._as_stroke(stroke, False, 0.0, 0.0)
        alive = rng.random(len(sset.valid)) < 0.7
        rad = float(rng.uniform(2.0, 30.0))
        one = rt._sample_bound(st, sset.grid, alive, rad, budget=10**9)
        chunked = sset.chunks.sample_bound(st, alive, rad)
        np.testing.assert_array_equal(chunked[0], one[0])
        np.testing.assert_allclose(chunked[1], one[1], rtol=1e-12)
        best, arg = _brute_coarse(db, proj, stroke)
        want = [(int(e), int(db.root_index[arg[e]]), float(best[e]))
                for e in np.lexsort((np.arange(len(best)), best))[:5]]
        monkeypatch.setattr(sset.chunks, "sample_bound",
                            lambda *a: calls.append(1) or chunked_bound(*a))
        res = retrieve(stroke, proj, keep=5, refine=0)
        got = [(res.example, res.strand, res.distance)]
        assert got + [(c.example, c.strand, c.distance) for c in res.candidates] == want, k
    assert calls  # the search went through the chunks


# ----------------------------------------------------------------------------------------------
# Stored projections
# ----------------------------------------------------------------------------------------------


def _summary(res):
    return (res.example, res.strand, res.distance, res.level, res.coarse_strand,
            res.candidates, res.evaluated)


@pytest.mark.parametrize("how", ["dict", "npz", "mmap"])
def test_round_tripped_projection_retrieves_the_same(db, tmp_path, how):
    from hairgraph.hair.retrieval import ProjectedDatabase

    camera = CAMERAS[4]
    proj = db.project(camera)
    proj.subsample_bound(5)
    arrays = proj.to_arrays()
    assert {"uv", "lo", "hi", "roots", "valid", "root_index", "sample_index", "grid_start",
            "grid_x", "grid_y", "grid_strand", "grid_meta", "h_s"} <= set(arrays)
    if how == "npz":
        np.savez(tmp_path / "p.npz", **arrays)
        arrays = np.load(tmp_path / "p.npz")
    elif how == "mmap":
        for k, v in arrays.items():
            np.save(tmp_path / f"{k}.npy", v)
        arrays = {k: np.load(tmp_path / f"{k}.npy", mmap_mode="r") for k in arrays}
    back = ProjectedDatabase.from_arrays(arrays, camera, full_strands=db.strands)
    assert np.array_equal(back.subsample_bound(5), proj.subsample_bound(5), equal_nan=True)
    assert set(back._h) == {5}  # h_S came back, not recomputed
    fresh = db.project(camera)  # no memoised full-resolution sets on either side
    back = ProjectedDatabase.from_arrays(fresh.to_arrays(), camera, full_strands=db.strands)
    rng = np.random.default_rng(42)
    for k in range(4):
        stroke = _random_stroke(rng, fresh, m=int(rng.integers(10, 40)))
        for kw in ({}, {"direction": True}, {"pin": int(rng.integers(12))},
                   {"pin": 3, "direction": True}, {"refine": 0, "keep": 6}):
            assert _summary(retrieve(stroke, back, **kw)) == _summary(retrieve(stroke, fresh,
                                                                               **kw)), (k, kw)


def _recording_store():
    """A ``full_store`` for ``ProjectedDatabase.from_arrays`` backed by a dict: (the examples
    it made, in order; the store function)."""
    store, made = {}, []

    def full_store(e, make):
        if e not in store:
            made.append(e)
            store[e] = make()
        return store[e]

    return made, full_store


def test_full_store_is_used_for_the_refinement(db):
    from hairgraph.hair.retrieval import ProjectedDatabase

    camera = CAMERAS[0]
    proj = db.project(camera)
    made, full_store = _recording_store()
    stroke = _random_stroke(np.random.default_rng(3), proj)
    want = _summary(retrieve(stroke, proj))
    for _ in range(2):  # a fresh object each time: the second reads the stored sets only
        back = ProjectedDatabase.from_arrays(proj.to_arrays(), camera, full_strands=db.strands,
                                             full_store=full_store)
        assert _summary(retrieve(stroke, back)) == want
    assert len(made) == len(set(made)) == 4


def test_from_arrays_rejects_incomplete_arrays(db):
    from hairgraph.hair.retrieval import ProjectedDatabase

    arrays = db.project(CAMERAS[0], full=False).to_arrays()
    del arrays["lo"]
    with pytest.raises(RetrievalError, match="lacks lo"):
        ProjectedDatabase.from_arrays(arrays, CAMERAS[0])


# ----------------------------------------------------------------------------------------------
# Per-stroke speed-ups (the editor): same results by other routes
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("budget", [20_000, 1_000])
def test_shrunk_sample_bound_and_all_examples_equal_brute_force(budget, monkeypatch):
    """A sample bound over its pair budget shrinks its radius and leaves the groups it does not
    cover to the box bound; keep = every example (NearestExample) gives each one's exact best."""
    from hairgraph.hair import retrieval as rt

    sdb, proj = _coarse_db(30, CAMERAS[1])
    monkeypatch.setattr(rt, "_GRID_BUDGET", budget)
    monkeypatch.setattr(rt, "_GRID_FULL_BUDGET", budget)
    shrunk = []
    real = rt._sample_bound
    monkeypatch.setattr(rt, "_sample_bound", lambda st, *a, **k: shrunk.append(a[2]) or real(
        st, *a, **k))
    rng = np.random.default_rng(7)
    for k in range(4):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(10, 50)))
        direction = k == 3
        best, arg = _brute_coarse(sdb, proj, stroke, direction=direction)
        for keep in (3, 12):
            res = retrieve(stroke, proj, keep=keep, refine=0, direction=direction)
            got = [(res.example, res.strand, res.distance)]
            got += [(c.example, c.strand, c.distance) for c in res.candidates]
            want = [(int(e), int(sdb.root_index[arg[e]]), float(best[e]))
                    for e in np.lexsort((np.arange(12), best))[:keep]]
            assert got == want, (k, keep)
    assert shrunk  # the sample bound ran (with a radius shrunk to the budget)


@pytest.mark.parametrize("box", [False, True])
def test_refine_examples_equals_a_pinned_retrieve(db, box, monkeypatch):
    """... with the sample bound, and with the box bound over every stroke point (the path a
    long stroke's refinement takes)."""
    from hairgraph.hair import retrieval as rt
    from hairgraph.hair.retrieval import refine_examples

    monkeypatch.setattr(rt, "_REFINE_BOX_PAIRS", -1 if box else 1 << 62)
    took = []
    real = rt._box_is_cheaper
    monkeypatch.setattr(rt, "_box_is_cheaper", lambda *a: took.append(real(*a)) or took[-1])
    camera = CAMERAS[2]
    proj = db.project(camera)
    rng = np.random.default_rng(11)
    for k in range(4):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(10, 40)))
        direction = k == 3
        examples = [int(e) for e in rng.choice(12, 3, replace=False)]
        # seeds: any strand (here a random one, or an out-of-range index) gives the same
        seeds = [(e, int(rng.integers(0, 450))) for e in examples]
        got = refine_examples(stroke, proj, seeds, direction=direction)
        for e, c in zip(examples, got, strict=True):
            r = retrieve(stroke, proj, keep=1, refine=1, pin=e, direction=direction)
            assert c is not None and (c.example, c.strand, c.distance, c.level) == (
                r.example, r.strand, r.distance, r.level)
            assert (c.distance, c.strand) == _brute_full(db, camera, stroke, e,
                                                          direction=direction)
    assert took and set(took) == {box}


def test_refinement_from_a_given_seed_takes_no_pass_over_the_roots(db, monkeypatch):
    """An example searched again from a valid given seed (the coarse pass's best strand)
    starts from that seed alone; without one (an index out of range) it seeds from the
    nearest roots. Both give the brute-force best (as the test above checks)."""
    from hairgraph.hair import retrieval as rt
    from hairgraph.hair.retrieval import refine_examples

    passes, real = [], rt.root_distances
    monkeypatch.setattr(rt, "root_distances", lambda *a: passes.append(1) or real(*a))
    camera = CAMERAS[2]
    proj = db.project(camera)
    stroke = _random_stroke(np.random.default_rng(5), proj, m=20)
    e = 3
    seed = int(np.flatnonzero(proj.full_set(e).valid)[0])
    (c,) = refine_examples(stroke, proj, [(e, seed)])
    assert not passes
    (out_of_range,) = refine_examples(stroke, proj, [(e, 10 ** 6)])
    assert passes
    assert (c.distance, c.strand) == (out_of_range.distance, out_of_range.strand) == \
        _brute_full(db, camera, stroke, e)


def test_store_full_stores_without_keeping_in_memory(db):
    from hairgraph.hair.retrieval import ProjectedDatabase

    camera = CAMERAS[0]
    proj = db.project(camera)
    made, full_store = _recording_store()
    back = ProjectedDatabase.from_arrays(proj.to_arrays(), camera, full_strands=db.strands,
                                         full_store=full_store)
    assert [back.store_full(e) for e in (2, 2, 5)] == [True, False, True]
    assert made == [2, 5] and not back._full  # stored, not kept
    stroke = _random_stroke(np.random.default_rng(5), proj)
    r = retrieve(stroke, back, pin=2)
    assert r.level == "full" and made == [2, 5]  # read from the store, not projected again
    assert (r.distance, r.strand) == _brute_full(db, camera, stroke, 2)
    no_store = ProjectedDatabase.from_arrays(proj.to_arrays(), camera, full_strands=db.strands)
    assert not no_store.store_full(2)


# ----------------------------------------------------------------------------------------------
# Distances up to a limit, and the nearest example by branch and bound (the editor)
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("one_by_one", [True, False])
@pytest.mark.parametrize("example_bound", [False, True])
def test_coarse_distances_are_exact_up_to_each_limit(one_by_one, example_bound, monkeypatch):
    """Without a limit every example's exact coarse best (as brute force); with per-example
    limits exact where D <= limit, inf above it and for -inf (whether the few examples are
    searched one by one or all in one pass, with or without the example bound)."""
    from hairgraph.hair import retrieval as rt

    monkeypatch.setattr(rt, "_FEW_EXAMPLES", 16 if one_by_one else 0)
    sdb, proj = _coarse_db(40, CAMERAS[4], example_bound)
    rng = np.random.default_rng(3)
    for k in range(4):
        stroke = _random_stroke(rng, proj, m=int(rng.integers(8, 40)))
        direction = k == 3
        best, _ = _brute_coarse(sdb, proj, stroke, direction=direction)
        assert np.array_equal(rt.coarse_distances(stroke, proj, direction=direction), best)
        limit = best * rng.choice([0.5, 0.999, 1.0, 1.001, 2.0], size=12)
        limit[[1, 5]] = -np.inf
        limit[2] = np.inf
        got = rt.coarse_distances(stroke, proj, limit, direction=direction)
        want = np.where(best <= limit, best, np.inf)
        assert np.array_equal(got, want), k
        assert np.isfinite(got).sum() >= 2 and np.isinf(got).sum() >= 3


def _brute_totals(sdb, proj, strokes):
    totals = np.zeros(12)
    for stroke in strokes:
        totals += _brute_coarse(sdb, proj, stroke)[0]
    return totals


def test_nearest_choice_is_the_argmin_of_the_summed_distances():
    """Branch and bound gives NearestExample's argmin over every prefix and subset of a set
    of strokes, and the bounds it leaves are true bounds (exact where it says so)."""
    from hairgraph.hair.nearest import StrokeBounds, nearest_choice

    sdb = SynthDB(41, invalid_fraction=0.1)
    sdb.coarse_valid[4] = False  # an example without a strand: inf everywhere, never chosen
    proj = sdb.project(CAMERAS[1], full=False)
    rng = np.random.default_rng(5)
    strokes = [_random_stroke(rng, proj, m=int(rng.integers(8, 40))) for _ in range(7)]
    bounds = [StrokeBounds(s, 1.0, proj) for s in strokes]
    choices = []
    for k in range(1, len(strokes) + 1):
        choice = nearest_choice(bounds[:k])
        assert choice == int(np.argmin(_brute_totals(sdb, proj, strokes[:k])))
        choices.append(choice)
    assert len(set(choices)) >= 2  # the strokes disagree: the sum decides
    for _ in range(5):
        sub = sorted(rng.choice(len(strokes), int(rng.integers(2, 6)), replace=False))
        choice = nearest_choice([bounds[i] for i in sub])
        assert choice == int(np.argmin(_brute_totals(sdb, proj, [strokes[i] for i in sub])))
    for stroke, b in zip(strokes, bounds, strict=True):
        best = _brute_coarse(sdb, proj, stroke)[0]
        assert np.isinf(best[4]) and not b.exact[4]
        assert np.all(b.lower <= best)
        assert np.array_equal(b.lower[b.exact], best[b.exact])
    # The bounds ruled some examples out without their distance.
    assert sum(int((~b.exact).sum()) for b in bounds) >= 10


def test_bounds_started_from_a_ranking_give_the_same_choice():
    """StrokeBounds from a coarse ranking (the editor's: Retrieve's exact best examples of
    the stroke) start exact on those examples and at the last one's D elsewhere, true
    bounds, and nearest_choice over them is NearestExample's argmin, as from a search."""
    from hairgraph.hair.nearest import StrokeBounds, nearest_choice

    sdb, proj = _coarse_db(43, CAMERAS[2])
    rng = np.random.default_rng(8)
    strokes = [_random_stroke(rng, proj, m=int(rng.integers(8, 40))) for _ in range(6)]
    bounds, plain = [], []
    for stroke in strokes:
        r = retrieve(stroke, proj, keep=4, refine=0)
        ranked = [(c.example, c.distance * 2.0) for c in (r, *r.candidates)]
        b = StrokeBounds(stroke, 2.0, proj, ranked)
        best = _brute_coarse(sdb, proj, stroke)[0] * 2.0
        order = np.lexsort((np.arange(len(best)), best))[:4]
        assert [e for e, _ in ranked] == order.tolist()  # the ranking is the exact top 4
        assert np.flatnonzero(b.exact).tolist() == sorted(order.tolist())
        assert np.all(b.lower <= best) and np.array_equal(b.lower[b.exact], best[b.exact])
        assert np.all(b.lower[~b.exact] == best[order[-1]])
        bounds.append(b)
        plain.append(StrokeBounds(stroke, 2.0, proj))
    for k in range(1, len(strokes) + 1):
        want = int(np.argmin(_brute_totals(sdb, proj, strokes[:k])))
        assert nearest_choice(bounds[:k]) == nearest_choice(plain[:k]) == want


def test_nearest_choice_breaks_a_tie_by_the_lowest_index():
    """Example 9 a copy of example 3: strokes along example 3 tie them, and the lower index
    wins, as np.argmin gives NearestExample's choice; scaled bounds sum as scaled."""
    from hairgraph.hair.nearest import StrokeBounds, nearest_choice

    sdb = SynthDB(42)
    sdb.coarse[9], sdb.coarse_valid[9] = sdb.coarse[3], sdb.coarse_valid[3]
    proj = sdb.project(CAMERAS[0], full=False)
    uv = proj.uv[3, np.flatnonzero(proj.valid[3])[:3]]
    strokes = [p[2:].astype(np.float32) for p in uv]
    bounds = [StrokeBounds(s, 2.5, proj) for s in strokes]
    assert nearest_choice(bounds) == 3
    assert bounds[0].exact[[3, 9]].all() and bounds[0].lower[3] == bounds[0].lower[9] == 0.0
    with pytest.raises(RetrievalError):
        nearest_choice([])
