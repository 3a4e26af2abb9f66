"""Similarity fitting of a foreign hairstyle's roots onto the scalp, with known answers."""

import numpy as np

from hairgraph.hair.align import Z_UP_TO_Y_UP, euler_xyz, fit_roots_to_scalp, umeyama


def cap(n=3000, radius=90.0, seed=0):
    """Points on the upper half of a sphere (a stand-in scalp), mm."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 1] = np.abs(v[:, 1]) * 0.9 + 0.1
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v * radius * np.array([0.85, 1.0, 1.1])


def test_umeyama_recovers_a_known_similarity():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 3))
    r = euler_xyz([10, -25, 40])
    dst = 2.5 * src @ r.T + np.array([3.0, -1.0, 7.0])
    s, rr, t = umeyama(src, dst)
    assert abs(s - 2.5) < 1e-9 and np.allclose(rr, r) and np.allclose(t, [3, -1, 7])


def test_euler_and_axis_conventions():
    assert np.allclose(euler_xyz([0, 0, 90]) @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(Z_UP_TO_Y_UP @ [0, 0, 1], [0, 1, 0])  # z up becomes y up
    assert np.isclose(np.linalg.det(Z_UP_TO_Y_UP), 1.0)


def test_fit_recovers_units_and_placement_of_a_partial_groom():
    scalp = cap()
    # A "foreign" groom covering the top and back of the scalp, in metres, 1.6 m up.
    true_roots = scalp[(scalp[:, 1] > 40) | (scalp[:, 2] < -20)][::3]
    foreign = (true_roots - [5, 1600, -12]) / 1000.0
    s, rr, t, rms = fit_roots_to_scalp(foreign, scalp, rotation=False)
    aligned = s * foreign @ rr.T + t
    assert abs(s - 1000.0) / 1000.0 < 0.03
    assert rms < 1.5
    assert np.mean(np.linalg.norm(aligned - true_roots, axis=1)) < 4.0


def test_fit_with_rotation_on_a_full_groom():
    scalp = cap()
    true_roots = scalp[::2]
    r = euler_xyz([0, 12, 0])
    foreign = ((true_roots - [0, 40, 0]) @ r) * 0.1  # cm, turned, offset
    s, rr, t, rms = fit_roots_to_scalp(foreign, scalp, rotation=True)
    assert abs(s - 10.0) / 10.0 < 0.03 and rms < 1.5
