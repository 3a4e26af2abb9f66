"""Known answers for the strand clusters of ALGORITHMS §9.1 (hairgraph.hair.clusters)."""

from __future__ import annotations

import numpy as np

from hairgraph.hair.clusters import _fill_empty, cluster_strands, strand_features


def _groups(groups: int = 6, per: int = 30, seed: int = 0):
    """Strands in well-separated groups: each group shares a root (within 0.5 mm) and a
    straight direction (within 0.3 mm noise per point); returns points and group labels."""
    rng = np.random.default_rng(seed)
    roots = rng.normal(0.0, 80.0, (groups, 3))
    dirs = rng.normal(0.0, 1.0, (groups, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    label = np.repeat(np.arange(groups), per)
    t = np.linspace(0.0, 150.0, 40)
    pts = (roots[label][:, None] + rng.normal(0.0, 0.5, (len(label), 1, 3))
           + dirs[label][:, None] * t[None, :, None] + rng.normal(0.0, 0.3, (len(label), 40, 3)))
    return pts, label


def test_separated_groups_come_back_exactly():
    for seed in range(5):
        pts, truth = _groups(seed=seed)
        c = cluster_strands(pts, k=6, seed=seed)
        assert c.count == 6
        for g in range(6):
            assert len(set(c.labels[truth == g])) == 1  # one cluster per group ...
        assert len(set(c.labels)) == 6  # ... and a different one for each


def test_centres_are_members_nearest_their_cluster_mean():
    pts, _ = _groups(groups=4, per=25)
    c = cluster_strands(pts, k=10, seed=1)
    assert c.count == 10
    np.testing.assert_array_equal(c.labels[c.centre], np.arange(10))
    f = strand_features(pts)
    for k in range(c.count):
        m = c.members(k)
        d = np.sum((f[m] - f[m].mean(axis=0)) ** 2, axis=1)
        assert m[np.argmin(d)] == c.centre[k]


def test_deterministic_with_the_seed():
    pts, _ = _groups(groups=5, per=20)
    a = cluster_strands(pts, k=12, seed=3)
    b = cluster_strands(pts, k=12, seed=3)
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.centre, b.centre)


def test_invalid_strands_are_left_out():
    pts, truth = _groups(groups=3, per=10)
    valid = np.ones(len(pts), dtype=bool)
    valid[[0, 11, 25]] = False
    pts[5] = np.nan  # a non-finite strand is invalid too
    given = valid.copy()
    c = cluster_strands(pts, k=3, valid=valid, seed=0)
    np.testing.assert_array_equal(valid, given)  # the caller's mask is not touched
    bad = ~valid
    bad[5] = True
    assert np.all(c.labels[bad] == -1)
    assert not np.isin(c.centre, np.flatnonzero(bad)).any()
    for g in range(3):
        assert len(set(c.labels[(truth == g) & ~bad])) == 1


def test_fewer_strands_than_clusters():
    pts, _ = _groups(groups=2, per=4)
    c = cluster_strands(pts, k=300, seed=0)
    assert c.count == 8
    np.testing.assert_array_equal(np.sort(c.centre), np.arange(8))
    assert len(set(c.labels)) == 8


def test_repeated_strands_make_one_cluster():
    pts = np.repeat(_groups(groups=1, per=1)[0], 10, axis=0)
    c = cluster_strands(pts, k=5, seed=0)
    assert c.count == 1
    assert np.all(c.labels == 0)


def test_no_valid_strands():
    pts, _ = _groups(groups=1, per=3)
    c = cluster_strands(pts, k=5, valid=np.zeros(3, dtype=bool))
    assert c.count == 0
    assert np.all(c.labels == -1)


def test_feature_blocks_have_unit_total_variance():
    pts, _ = _groups()
    f = strand_features(pts)
    assert f.shape == (len(pts), 33)
    assert np.isclose(np.sum(np.var(f[:, :3], axis=0)), 1.0)
    assert np.isclose(np.sum(np.var(f[:, 3:], axis=0)), 1.0)
    # The shape block is root-aligned: moving every strand changes only the root block
    # (up to the float32 of the arc-length resampling).
    g = strand_features(pts + np.array([5.0, -3.0, 2.0]))
    np.testing.assert_allclose(g[:, 3:], f[:, 3:], atol=1e-4)
    assert strand_features(pts, length_weight=1.0).shape == (len(pts), 34)


def test_empty_cluster_takes_the_farthest_member_of_the_largest():
    x = np.array([[0.0], [0.1], [0.2], [5.0], [10.0]])
    centres = np.array([[0.5], [100.0]])  # cluster 1 is empty
    labels = np.zeros(5, dtype=np.int64)
    out = _fill_empty(x, centres, labels)
    np.testing.assert_array_equal(out, [0, 0, 0, 0, 1])
    np.testing.assert_array_equal(centres[1], [10.0])
