"""Known answers for the shared geometry helpers: twist-free frames, helices, k-means."""

from __future__ import annotations

import numpy as np
import pytest

from hairgraph.hair.frames import frames_along, tangents, transport_frames
from hairgraph.hair.helix import (
    helix_curvature,
    helix_offsets,
    helix_points,
    helix_speed,
    helix_torsion,
)
from hairgraph.hair.kmeans import kmeans


def _orthonormal(u, v, t, atol=1e-5):
    for a, b in ((u, v), (u, t), (v, t)):
        np.testing.assert_allclose(np.einsum("...i,...i", a, b), 0.0, atol=atol)
    for a in (u, v):
        np.testing.assert_allclose(np.linalg.norm(a, axis=-1), 1.0, atol=atol)


def test_straight_line_has_constant_frames():
    x = np.zeros((3, 50, 3))
    x[..., 1] = -np.linspace(0.0, 100.0, 50)  # three strands hanging straight down
    u, v = transport_frames(x, None)
    np.testing.assert_allclose(u, np.broadcast_to(u[:, :1], u.shape), atol=1e-6)
    np.testing.assert_allclose(v, np.broadcast_to(v[:, :1], v.shape), atol=1e-6)
    _orthonormal(u, v, tangents(x))


def test_frames_follow_a_helix_orthonormal_and_twist_free():
    t = np.linspace(0.0, 6 * np.pi, 400)
    x = helix_points(t, 10.0, 30.0)[None]
    u, v = transport_frames(x, np.array([[1.0, 0.0, 0.0]]), coarse=400)
    tan = tangents(x)
    _orthonormal(u, v, tan, atol=1e-4)
    # Twist-free: u changes only along the tangent (du . v ~ 0 between neighbours).
    du = np.diff(u[0], axis=0)
    assert np.abs(np.einsum("ki,ki->k", du, v[0, 1:])).max() < 2e-3


def test_frames_along_one_polyline():
    c = np.stack([np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)], axis=1)
    u, v = frames_along(c)
    assert u.shape == v.shape == (10, 3)
    _orthonormal(u, v, np.broadcast_to([1.0, 0.0, 0.0], (10, 3)))


@pytest.mark.parametrize("handedness", [1, -1])
def test_helix_curvature_and_torsion_match_finite_differences(handedness):
    r, pitch = 6.0, 22.0
    c = pitch / (2 * np.pi)
    assert helix_curvature(r, pitch) == pytest.approx(r / (r * r + c * c))
    assert helix_torsion(r, pitch, handedness) == pytest.approx(handedness * c / (r * r + c * c))
    # Numerical curvature and torsion of the sampled curve.
    t = np.linspace(0.0, 4 * np.pi, 4001)
    x = helix_points(t, r, pitch, handedness)
    dt = t[1] - t[0]
    d1 = np.gradient(x, dt, axis=0)
    d2 = np.gradient(d1, dt, axis=0)
    d3 = np.gradient(d2, dt, axis=0)
    cr = np.cross(d1, d2)
    kappa = np.linalg.norm(cr, axis=1) / np.linalg.norm(d1, axis=1) ** 3
    tau = np.einsum("ki,ki->k", cr, d3) / np.einsum("ki,ki->k", cr, cr)
    mid = slice(10, -10)
    np.testing.assert_allclose(kappa[mid], helix_curvature(r, pitch), rtol=1e-4)
    np.testing.assert_allclose(tau[mid], helix_torsion(r, pitch, handedness), rtol=1e-3)


def test_helix_speed_and_offsets():
    r, pitch = 3.0, 9.0
    t = np.linspace(0.0, 2 * np.pi, 100001)
    x = helix_points(t, r, pitch)
    arc = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
    assert arc / pitch == pytest.approx(helix_speed(r, pitch), rel=1e-6)
    du, dv = helix_offsets(np.array([0.0, pitch / 4]), r, pitch, 0.0)
    np.testing.assert_allclose(du, [r, 0.0], atol=1e-12)
    np.testing.assert_allclose(dv, [0.0, r], atol=1e-12)
    assert helix_offsets(pitch / 4, r, pitch, 0.0, handedness=-1)[1] == pytest.approx(-r)
    with pytest.raises(ValueError):
        helix_points(t, r, pitch, handedness=0)


def test_kmeans_recovers_well_separated_blobs():
    rng = np.random.default_rng(3)
    centres = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 0.0], [0.0, 100.0, 0.0], [0.0, 0.0, 100.0]])
    truth = np.repeat(np.arange(4), 50)
    x = centres[truth] + rng.normal(0.0, 2.0, (200, 3))
    found, labels = kmeans(x, 4, np.random.default_rng(0), iterations=20)
    # Same partition up to a relabelling, centres within a few mm of the truth.
    for c in range(4):
        assert len(set(labels[truth == c])) == 1
    assert len(set(labels)) == 4
    order = np.argmin(np.linalg.norm(found[:, None] - centres[None], axis=2), axis=0)
    np.testing.assert_allclose(found[order], centres, atol=1.0)


def test_kmeans_is_seeded_and_clips_k():
    x = np.random.default_rng(1).normal(size=(30, 2))
    a = kmeans(x, 5, np.random.default_rng(7))[1]
    b = kmeans(x, 5, np.random.default_rng(7))[1]
    np.testing.assert_array_equal(a, b)
    centres, labels = kmeans(x[:3], 10, np.random.default_rng(0))
    assert centres.shape == (3, 2) and labels.shape == (3,)
    with pytest.raises(ValueError):
        kmeans(np.zeros((0, 2)), 2, np.random.default_rng(0))
