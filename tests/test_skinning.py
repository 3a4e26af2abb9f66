"""Known answers for twist-free bone frames (ALGORITHMS §9.4) and linear blend skinning (§9.5)."""

from __future__ import annotations

import numpy as np
import pytest

from hairgraph.hair.frames import bishop_frames, edge_tangents, transport_frames
from hairgraph.hair.helix import helix_points, helix_torsion


def _assert_rotations(f, atol=1e-9):
    eye = np.broadcast_to(np.eye(3), f.shape)
    np.testing.assert_allclose(np.swapaxes(f, -1, -2) @ f, eye, atol=atol)
    np.testing.assert_allclose(np.linalg.det(f), 1.0, atol=atol)


# ---------------------------------------------------------------------------------------------
# Bishop frames (§9.4)
# ---------------------------------------------------------------------------------------------


def test_bishop_frames_are_orthonormal_with_the_edge_tangent_first():
    rng = np.random.default_rng(0)
    x = np.cumsum(rng.normal(size=(7, 60, 3)), axis=1)
    f = bishop_frames(x, rng.normal(size=(7, 3)))
    assert f.shape == (7, 59, 3, 3)
    _assert_rotations(f)
    np.testing.assert_allclose(f[..., 0], edge_tangents(x), atol=1e-12)


def test_bishop_frames_start_from_the_reference_made_perpendicular():
    x = np.stack([np.zeros(5), -np.arange(5.0), np.zeros(5)], axis=1)[None]  # straight down
    f = bishop_frames(x, np.array([0.3, 0.4, 1.0]))  # y component is along the tangent
    np.testing.assert_allclose(f[0, :, :, 1], np.broadcast_to([0.3, 0.0, 1.0] / np.hypot(0.3, 1),
                                                             (4, 3)), atol=1e-12)


def test_planar_curve_has_zero_twist():
    # A wiggly curve in the plane z = 0: the plane normal is transported unchanged, and a
    # reference in the plane stays in the plane.
    s = np.linspace(0.0, 60.0, 120)
    x = np.stack([s, 8.0 * np.sin(s / 5.0) + 0.02 * s * s, np.zeros_like(s)], axis=1)[None]
    f = bishop_frames(x, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(f[0, :, :, 1], np.broadcast_to([0.0, 0.0, 1.0], (119, 3)),
                               atol=1e-12)
    g = bishop_frames(x, np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(g[0, :, 2, 1], 0.0, atol=1e-12)  # u stays in the plane
    np.testing.assert_allclose(np.abs(g[0, :, 2, 2]), 1.0, atol=1e-12)  # v is the normal


@pytest.mark.parametrize("handedness", [1, -1])
def test_frame_turns_about_the_tangent_at_minus_the_torsion_on_a_helix(handedness):
    # Relative to the Frenet frame (N, B), a twist-free frame turns at -tau per mm of arc.
    r, pitch = 5.0, 20.0
    t = np.linspace(0.0, 6 * np.pi, 601)
    x = helix_points(t, r, pitch, handedness)[None]
    f = bishop_frames(x, np.array([0.0, 0.0, 1.0]))[0]
    mid = 0.5 * (t[1:] + t[:-1])  # a chord's principal normal points at the axis
    normal = np.stack([-np.cos(mid), -handedness * np.sin(mid), np.zeros_like(mid)], axis=1)
    binormal = np.cross(f[:, :, 0], normal)
    u = f[:, :, 1]
    angle = np.unwrap(np.arctan2((u * binormal).sum(1), (u * normal).sum(1)))
    ds = np.linalg.norm(np.diff(x[0], axis=0), axis=1)
    s = np.cumsum(ds) - 0.5 * ds
    rate, _ = np.polyfit(s, angle, 1)
    assert rate == pytest.approx(-helix_torsion(r, pitch, handedness), rel=1e-3)
    assert abs(angle[-1] - angle[0]) > 1.0  # it really turns (about 3 rad over 3 turns)


def test_zero_length_edges_keep_the_previous_frame():
    x = np.array([[[0, 0, 0], [0, -1, 0], [0, -1, 0], [1, -2, 0], [1, -2, 0]]], float)
    t = edge_tangents(x)
    np.testing.assert_allclose(t[0, 1], t[0, 0])
    np.testing.assert_allclose(t[0, 3], t[0, 2])
    f = bishop_frames(x, np.array([0.0, 0.0, 1.0]))
    _assert_rotations(f)
    np.testing.assert_allclose(f[0, 1], f[0, 0], atol=1e-12)


def test_rotating_the_curve_rotates_its_frames():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.normal(size=(1, 40, 3)), axis=1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    u0 = rng.normal(size=3)
    f = bishop_frames(x, u0)
    g = bishop_frames(x @ q.T, q @ u0)
    np.testing.assert_allclose(g, q @ f, atol=1e-9)


def test_transport_frames_keep_their_float32_api():
    x = np.cumsum(np.random.default_rng(4).normal(size=(3, 30, 3)), axis=1)
    u, v = transport_frames(x, None)
    assert u.dtype == v.dtype == np.float32 and u.shape == (3, 30, 3)
