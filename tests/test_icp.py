"""Known answers for the non-rigid ICP of curves (ALGORITHMS §9.3)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import uniform_filter1d

from hairgraph.hair.curve_kernels import closest_on_polylines
from hairgraph.hair.icp import (
    _bending_bands,
    _fit_step,
    curl_stiffness,
    nonrigid_icp,
    normalised_arc,
    stiffness_schedule,
)

S = np.linspace(0.0, 1.0, 100)


def _wavy(length=150.0):
    """(100, 3) a smooth wavy strand hanging down from the origin, mm."""
    return np.stack([10 * np.sin(3 * S), -length * S, 5 * np.cos(2 * S) - 5], axis=-1)


def _bend(x, pivot, angle, shift=(0.0, 0.0, 0.0)):
    """x with its samples from ``pivot`` on rotated by ``angle`` about z there, then shifted."""
    c, s = np.cos(angle), np.sin(angle)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = x.copy()
    out[pivot:] = (x[pivot:] - x[pivot]) @ rz.T + x[pivot]
    return out + np.asarray(shift)


def _distance_to(y, target, window=0.15):
    """(C, n) distance of each sample of y to its windowed closest point on target."""
    y = np.ascontiguousarray(y, dtype=np.float64)
    target = np.ascontiguousarray(target, dtype=np.float64)
    out, dist = np.empty_like(y), np.empty(y.shape[:2])
    closest_on_polylines(y, normalised_arc(y), target, normalised_arc(target), window, out, dist)
    return dist


def test_a_curve_converges_to_a_translated_bent_copy_of_itself():
    source = _wavy()[None]
    target = _bend(_wavy(), 40, 0.6, shift=(5.0, 3.0, -2.0))[None]
    r = nonrigid_icp(source, target)
    assert r.points.shape == (1, 100, 3) and r.mean_distance.shape == (1, 41)
    h = r.mean_distance[0]
    assert h[0] > 10.0  # the bend is far off at the start (after the root moved)
    assert np.all(np.diff(h) <= 1e-9)  # the error never grows
    assert h[-1] < 0.02
    assert _distance_to(r.points, target).mean() < 0.02


def test_the_root_moves_onto_the_targets_root_and_stays_there():
    source = _wavy()[None]
    target = (_wavy() + [3.0, -2.0, 4.0])[None]  # a pure translation: the root move aligns it
    r = nonrigid_icp(source, target)
    np.testing.assert_array_equal(r.points[:, 0], target[:, 0].astype(np.float32))
    np.testing.assert_allclose(r.mean_distance, 0.0, atol=1e-9)
    assert _distance_to(r.points, target).max() < 1e-4


def test_the_root_stays_pinned_while_the_rest_moves():
    source = _wavy()[None]
    target = _bend(_wavy(), 0, 0.5)[None]  # rotated about the (shared) root
    r = nonrigid_icp(source, target)
    np.testing.assert_array_equal(r.points[0, 0], source[0, 0].astype(np.float32))
    assert np.linalg.norm(r.points[0, -1] - source[0, -1]) > 50.0
    assert _distance_to(r.points, target).mean() < 0.05


def _helix_about_an_arc(radius=4.0, pitch=20.0, length=200.0):
    """A helix about the y axis (source) and the quarter-ish arc it should follow (target)."""
    k = 2 * np.pi * length * S / pitch
    source = np.stack([radius * np.sin(k), -length * S, -radius * np.cos(k)], axis=-1)
    source -= source[0]
    th = S  # one radian of arc of radius `length`
    target = np.stack([length * (1 - np.cos(th)), -length * np.sin(th), 0 * S], axis=-1)
    period = np.hypot(pitch, 2 * np.pi * radius)  # arc length per turn
    spacing = np.linalg.norm(np.diff(source, axis=0), axis=1).mean()
    return source, target, period, spacing


def test_curl_stiffness_keeps_the_curls_and_follows_the_course():
    radius, pitch = 4.0, 20.0
    source, target, period, spacing = _helix_about_an_arc(radius, pitch)
    source = source + [0.0, 0.0, radius]  # the helix axis through the root
    lam = curl_stiffness(period, spacing)
    per_turn = int(round(100 * pitch / 200.0))
    kept = nonrigid_icp(source[None], target[None], lambda_end=lam).points[0]
    flat = nonrigid_icp(source[None], target[None], lambda_end=1.0).points[0]
    course = uniform_filter1d(kept.astype(np.float64), per_turn, axis=0, mode="nearest")
    assert _distance_to(course[None], target[None])[0, per_turn:-per_turn].mean() < 1.0
    assert _distance_to(kept[None], target[None]).mean() > 0.7 * radius  # curls survive
    assert _distance_to(flat[None], target[None]).mean() < 0.2 * radius  # λ_end = 1 irons


def test_curves_are_solved_together_as_they_would_be_one_by_one():
    rng = np.random.default_rng(1)
    base = _wavy()
    targets = np.stack([_bend(base, p, a, rng.normal(size=3))
                        for p, a in ((20, 0.3), (50, -0.5), (70, 0.9))])
    sources = np.stack([base, base + rng.normal(0, 0.5, (100, 3)), base[::-1] * [1, -1, 1]])
    lam = np.array([1.0, 10.0, 40.0])
    together = nonrigid_icp(sources, targets, lambda_end=lam, huber_mm=5.0)
    for c in range(3):
        alone = nonrigid_icp(sources[c:c + 1], targets[c:c + 1], lambda_end=lam[c],
                             huber_mm=5.0)
        np.testing.assert_allclose(together.points[c], alone.points[0], atol=1e-5)
        np.testing.assert_allclose(together.mean_distance[c], alone.mean_distance[0])


@pytest.mark.parametrize("n", [2, 3, 4, 30])
def test_each_step_solves_the_weighted_bending_system(n):
    rng = np.random.default_rng(n)
    lsec = np.zeros((max(n - 2, 0), n))
    for r in range(n - 2):
        lsec[r, r:r + 3] = (1.0, -2.0, 1.0)
    bend = (lsec.T @ lsec)[1:, 1:]
    src, corr = rng.normal(size=(3, n, 3)), rng.normal(size=(3, n, 3))
    dist = rng.uniform(0.0, 10.0, (3, n))
    lam = np.array([0.5, 10.0, 1e3])
    d = _fit_step(src, corr, dist, lam, _bending_bands(n), 5.0)
    np.testing.assert_array_equal(d[:, 0], 0.0)
    for c in range(3):
        w = 5.0 / np.maximum(dist[c, 1:], 5.0)
        ref = np.linalg.solve(np.diag(w) + lam[c] * bend, w[:, None] * (corr[c, 1:] - src[c, 1:]))
        np.testing.assert_allclose(d[c, 1:], ref, atol=1e-9)


def test_curl_stiffness_gives_the_filter_gain_asked_for():
    h, p = 2.5, 20.0
    lam = curl_stiffness(p, h)
    assert lam == pytest.approx(26.2, abs=0.1)  # ALGORITHMS §9.3's example: about 25
    gain = 1.0 / (1.0 + lam * (2 * np.sin(np.pi * h / p)) ** 4)
    assert gain == pytest.approx(0.1)
    assert 1.0 / (1.0 + lam * (2 * np.sin(np.pi * h / (5 * p))) ** 4) > 0.9  # the course
    np.testing.assert_array_equal(curl_stiffness([np.inf, np.nan, -1.0, 1.0], h), 1.0)
    assert curl_stiffness(1e4, h) == 1e3  # capped at λ_0


def test_stiffness_schedule_is_geometric_from_start_to_end():
    lam = stiffness_schedule(40, np.array([1.0, 25.0]))
    assert lam.shape == (40, 2)
    np.testing.assert_allclose(lam[0], 1e3)
    np.testing.assert_allclose(lam[-1], [1.0, 25.0])
    ratio = lam[1:] / lam[:-1]
    np.testing.assert_allclose(ratio, np.broadcast_to(ratio[:1], ratio.shape))


def test_correspondences_stay_within_their_arc_length_window():
    # A hairpin: the far leg is 1 mm away from the near leg; without the window the tip half
    # of a straight source would match the near leg.
    leg = np.linspace(0.0, 100.0, 50)
    hairpin = np.concatenate([np.stack([0 * leg, -leg, 0 * leg], 1),
                              np.stack([1 + 0 * leg, -leg[::-1], 0 * leg], 1)])[None]
    probe = np.array([[[0.0, -30.0, 0.0], [0.0, -30.0, 0.0]]])
    out, dist = np.empty_like(probe), np.empty((1, 2))
    closest_on_polylines(probe, np.array([[0.15, 0.85]]), hairpin, normalised_arc(hairpin),
                         0.15, out, dist)
    np.testing.assert_allclose(out[0, 0], [0.0, -30.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(out[0, 1], [1.0, -30.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(dist[0], [0.0, 1.0], atol=1e-9)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="icp"):
        nonrigid_icp(np.zeros((2, 10, 3)), np.zeros((3, 10, 3)))
    with pytest.raises(ValueError, match="icp"):
        nonrigid_icp(np.zeros((1, 1, 3)), np.zeros((1, 10, 3)))
