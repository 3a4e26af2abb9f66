"""The example bound (ALGORITHMS §3.4): per-example distance fields of projected samples give
a lower bound of every strand's Eq. 1 distance, checked against brute force and on a known
distance."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as hst

from hairgraph.hair.example_bound import ExampleBound


def _brute(points: np.ndarray, uv: np.ndarray, ok: np.ndarray, block: int) -> np.ndarray:
    """(G,) sum over the points of the distance to the group's nearest usable sample."""
    out = []
    for g in range(len(ok) // block):
        s = uv[g * block:(g + 1) * block][ok[g * block:(g + 1) * block]].reshape(-1, 2)
        if not len(s):
            out.append(np.inf)
            continue
        d = np.linalg.norm(points[:, None, :].astype(np.float64) - s[None], axis=2)
        out.append(d.min(axis=1).sum())
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(seed=hst.integers(0, 2**32 - 1), groups=hst.integers(1, 6), block=hst.integers(1, 8),
       cell=hst.floats(0.5, 12.0), spread=hst.floats(1.0, 400.0))
def test_bound_never_exceeds_the_nearest_sample_sum(seed, groups, block, cell, spread):
    """Points inside and far outside the box (clipped), groups with no usable strand."""
    rng = np.random.default_rng(seed)
    uv = (spread * rng.normal(size=(groups * block, 9, 2))).astype(np.float32)
    ok = rng.random(groups * block) >= 0.2
    lo, hi = uv.reshape(-1, 2).min(0), uv.reshape(-1, 2).max(0)
    box = ExampleBound.build(uv, ok, block, float(lo[0]), float(lo[1]),
                             float(hi[0] - lo[0]), float(hi[1] - lo[1]), cell)
    points = (3 * spread * rng.normal(size=(int(rng.integers(1, 30)), 2))).astype(np.float32)
    want = _brute(points, uv, ok, block)
    got = box.lower_bounds(points)
    assert got.shape == (groups,)
    assert np.all(got >= 0)
    assert np.all(got <= want)


def test_bound_is_within_two_cells_a_point_of_a_known_distance():
    """One sample at (100, 100); points 50 px away: the bound is 50 px a point less at most
    (sqrt 2 + 1) cells (the cell corners and the floored field), and never more."""
    uv = np.array([[[100.0, 100.0], [100.0, 100.0]]], np.float32)
    far = np.array([[[400.0, 400.0], [400.0, 400.0]]], np.float32)  # a second example
    box = ExampleBound.build(np.concatenate([uv, far]), np.ones(2, bool), 1, 0.0, 0.0,
                             512.0, 512.0, 2.0)
    angles = np.linspace(0, 2 * np.pi, 7, endpoint=False)
    points = 100.0 + 50.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    near, other = box.lower_bounds(points)
    assert 7 * (50.0 - (np.sqrt(2) + 1) * 2.0) <= near <= 7 * 50.0
    assert other > near  # the second example is farther from every point
    # a point past the box's edge is clipped onto it: still a bound
    (edge, _), = [box.lower_bounds(np.array([[-300.0, 100.0]]))]
    assert 100.0 - (np.sqrt(2) + 1) * 2.0 <= edge <= 400.0


def test_the_cell_grows_to_keep_the_fields_small(monkeypatch):
    from hairgraph.hair import example_bound

    monkeypatch.setattr(example_bound, "MAX_BYTES", 10_000)
    uv = np.zeros((4, 3, 2), np.float32)
    box = ExampleBound.build(uv, np.ones(4, bool), 1, 0.0, 0.0, 1000.0, 1000.0, 2.0)
    assert box.dist.nbytes <= 10_000 * 1.1
    assert box.cell > 2.0
