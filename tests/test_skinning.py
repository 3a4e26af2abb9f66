"""Known answers for twist-free bone frames (ALGORITHMS §9.4) and linear blend skinning (§9.5)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hairgraph.hair.frames import bishop_frames, edge_tangents, transport_frames
from hairgraph.hair.helix import helix_points, helix_torsion
from hairgraph.hair.resample import arc_lengths
from hairgraph.hair.skinning import (
    BONES_PER_SAMPLE,
    EPS_MM,
    FADE_MM,
    FRAMES,
    blend,
    bone_transforms,
    cluster_rigid_motions,
    limit_swing,
    offset_transfer,
    pin_roots,
    root_rotation,
    skin,
    skinning_weights,
)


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


# ---------------------------------------------------------------------------------------------
# Bone transforms, weights and linear blend skinning (§9.5)
# ---------------------------------------------------------------------------------------------

S = np.linspace(0.0, 1.0, 100)


def _centres():
    """(2, 100, 3) two curved centre strands (they leave their first edge's line), mm."""
    a = np.stack([20 * np.sin(2 * S), 90 - 150 * S, 10 * (1 - np.cos(3 * S))], axis=-1)
    b = np.stack([60 + 15 * S * S, 80 - 120 * S, -8 * np.sin(4 * S)], axis=-1)
    return np.stack([a, b])


def _members(rest, count=12, seed=0):
    """Members around their centre strands: a constant offset plus a smooth wander, mm."""
    rng = np.random.default_rng(seed)
    labels = np.arange(count) % rest.shape[0]
    offset = rng.normal(0.0, 3.0, (count, 1, 3))
    wander = np.cumsum(rng.normal(0.0, 0.05, (count, rest.shape[1], 3)), axis=1)
    return rest[labels] + offset + wander, labels


def _random_rotation(seed):
    q = Rotation.random(random_state=seed).as_matrix()
    return q, np.random.default_rng(seed).normal(0.0, 20.0, 3)


def test_identity_deformation_leaves_members_unchanged():
    rest = _centres()
    members, labels = _members(rest)
    out = skin(members, labels, rest, rest.copy())
    assert out.dtype == np.float64
    np.testing.assert_allclose(out, members, atol=1e-6)


@pytest.mark.parametrize("frames", FRAMES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_rigid_motion_of_the_centre_moves_its_members_rigidly(seed, frames):
    rest = _centres()
    members, labels = _members(rest)
    q, b = _random_rotation(seed)
    bones = bone_transforms(rest, rest @ q.T + b, frames=frames)
    np.testing.assert_allclose(bones.rotation, np.broadcast_to(q, bones.rotation.shape),
                               atol=1e-9)
    idx, w = skinning_weights(members, labels, bones)
    np.testing.assert_allclose(blend(members, labels, idx, w, bones), members @ q.T + b,
                               atol=1e-9)
    # The whole skin: roots stay where they were, the rest moves rigidly past the fade.
    out = skin(members, labels, rest, rest @ q.T + b, frames=frames)
    np.testing.assert_array_equal(out[:, 0], members[:, 0])
    past = arc_lengths(members) >= FADE_MM
    np.testing.assert_allclose(out[past], (members @ q.T + b)[past], atol=1e-4)


def test_rest_frames_do_not_pick_up_the_twist_a_wiggle_gives_transported_ones():
    # A straight rest strand along -y and a guide whose tangent runs once round a cone of
    # half-angle β about -y and comes back to -y: parallel transport along the guide returns
    # turned about -y by the cone's solid angle 2π(1 − cos β) (its holonomy), so its last
    # bones twist the members round the strand although the guide ends exactly along the
    # rest. The rest frames turn each bone only by the least rotation onto its tangent: the
    # last bones are the identity, and every bone turns by exactly the tangent's angle.
    n, beta = 121, np.radians(30.0)
    phase = np.clip((np.arange(n - 1) - 20) / 80.0, 0.0, 1.0) * 2 * np.pi
    tilt = np.where((phase > 0) & (phase < 2 * np.pi), beta, 0.0)
    tangents = np.stack([np.sin(tilt) * np.cos(phase), -np.cos(tilt),
                         np.sin(tilt) * np.sin(phase)], axis=-1)
    guide = np.concatenate([[np.zeros(3)], np.cumsum(2.0 * tangents, axis=0)])[None]
    rest = np.stack([np.zeros(n), -2.0 * np.arange(n), np.zeros(n)], axis=-1)[None]
    turn = {f: bone_transforms(rest, guide, frames=f).rotation[0] for f in FRAMES}
    angle = {f: np.linalg.norm(Rotation.from_matrix(r).as_rotvec(), axis=-1)
             for f, r in turn.items()}
    np.testing.assert_allclose(turn["rest"][-10:], np.broadcast_to(np.eye(3), (10, 3, 3)),
                               atol=1e-9)
    np.testing.assert_allclose(angle["rest"], tilt, atol=1e-6)
    holonomy = 2 * np.pi * (1 - np.cos(beta))  # 0.842 rad for the circle; the tangents
    twist = Rotation.from_matrix(turn["transport"][-1]).as_rotvec()  # run an 80-gon in it
    np.testing.assert_allclose(np.abs(twist @ [0.0, -1.0, 0.0]), holonomy, rtol=0.04)
    np.testing.assert_allclose(np.linalg.norm(twist), np.abs(twist[1]), atol=1e-9)


def test_unknown_frames_are_refused():
    rest = _centres()[:1]
    with pytest.raises(ValueError, match="frames"):
        bone_transforms(rest, rest, frames="bishop")


def test_turning_a_curved_centre_about_its_first_edge_turns_its_members():
    # The minimal rotation between first tangents is the identity here: the turn about the
    # tangent must come from the strand's shape (root_rotation).
    rest = _centres()[:1]
    members, labels = _members(rest, count=3)
    t0 = edge_tangents(rest)[0, 0]
    q = Rotation.from_rotvec(t0 * np.radians(90.0)).as_matrix()
    deformed = (rest - rest[:, :1]) @ q.T + rest[:, :1]
    np.testing.assert_allclose(root_rotation(rest, deformed)[0], q, atol=1e-9)
    bones = bone_transforms(rest, deformed)
    idx, w = skinning_weights(members, labels, bones)
    expected = (members - rest[:, :1]) @ q.T + rest[:, :1]
    np.testing.assert_allclose(blend(members, labels, idx, w, bones), expected, atol=1e-9)


def test_a_straight_centre_gets_the_minimal_root_rotation():
    rest = np.stack([np.zeros(20), -np.arange(20.0), np.zeros(20)], axis=1)[None]
    q = Rotation.from_rotvec([0.0, 0.0, 0.7]).as_matrix()  # tilts the line
    r = root_rotation(rest, rest @ q.T)
    np.testing.assert_allclose(r[0], q, atol=1e-12)  # minimal: about z, no turn about y
    spun = Rotation.from_rotvec([0.0, 1.5, 0.0]).as_matrix()  # about the line: invisible
    np.testing.assert_allclose(root_rotation(rest, rest @ spun.T)[0], np.eye(3), atol=1e-12)


def test_weights_of_a_sample_beside_a_straight_centre():
    # Bones of 1 mm along -y; a sample 3 mm out from the middle of bone 50.
    rest = np.stack([np.zeros(101), -np.arange(101.0), np.zeros(101)], axis=1)[None]
    bones = bone_transforms(rest, rest)
    x = np.stack([np.full(100, 3.0), -np.arange(100.0) - 0.5, np.zeros(100)], axis=1)[None]
    idx, w = skinning_weights(x, np.array([0]), bones)
    idx, w = idx[:, 50:], w[:, 50:]  # sample 50 is at (3, -50.5, 0)
    d = np.array([3.0, np.hypot(3, 0.5), np.hypot(3, 0.5), np.hypot(3, 1.5)])
    expect = (d + EPS_MM) ** -2
    np.testing.assert_allclose(np.sort(w[0, 0])[::-1], expect / expect.sum(), rtol=1e-5)
    assert idx[0, 0, 0] == 50 and set(idx[0, 0, 1:3]) == {49, 51}
    assert idx[0, 0, 3] in (48, 52)
    np.testing.assert_allclose(w.sum(-1), 1.0, rtol=1e-6)
    assert np.all(np.diff(w[0], axis=-1) <= 1e-7)  # nearest first, heaviest first


def test_weights_sum_to_one_over_four_bones_for_every_sample():
    rest = _centres()
    members, labels = _members(rest, count=20)
    idx, w = skinning_weights(members, labels, bone_transforms(rest, rest))
    assert idx.shape == w.shape == (20, 100, BONES_PER_SAMPLE)
    np.testing.assert_allclose(w.sum(-1), 1.0, rtol=1e-6)
    assert (w > 0).all() and (idx >= 0).all() and (idx < 99).all()


def test_bones_come_from_the_samples_own_part_of_the_centre():
    # A hairpin centre: the far leg runs back up 1 mm beside the near leg. A sample lying on
    # the far leg but a quarter of the way along its member must use near-leg bones.
    leg = np.linspace(0.0, 100.0, 50)
    rest = np.concatenate([np.stack([0 * leg, -leg, 0 * leg], 1),
                           np.stack([1 + 0 * leg, -leg[::-1], 0 * leg], 1)])[None]
    bones = bone_transforms(rest, rest)
    member = np.stack([0 * leg, -leg, 0 * leg], 1)[None] + [1.0, 0.0, 0.0]  # on the far leg
    idx, _ = skinning_weights(member, np.array([0]), bones)
    # Samples up to 0.3 of the centre's length away from the bend (60 mm) may not reach it.
    near = arc_lengths(member)[0] < 0.3 * arc_lengths(rest)[0, -1]
    assert near.sum() > 25 and (idx[0, near] < 49).all()  # near-leg bones (0..48) only
    idx, _ = skinning_weights(member, np.array([0]), bones, window=1.0)  # no window
    assert (idx[0, near, 0] >= 50).all()  # the nearest bones are then the far leg's


def test_samples_past_the_centres_length_use_its_last_bone():
    rest = np.stack([np.zeros(11), -np.arange(11.0) * 10, np.zeros(11)], axis=1)[None]  # 100 mm
    member = np.stack([np.full(31, 2.0), -np.arange(31.0) * 10, np.zeros(31)], axis=1)[None]
    bones = bone_transforms(rest, rest)
    idx, w = skinning_weights(member, np.array([0]), bones)
    far = arc_lengths(member)[0] > 1.2 * 100.0 + 1e-9
    assert far.sum() == 18
    np.testing.assert_array_equal(idx[0, far, 0], 9)
    np.testing.assert_allclose(w[0, far, 0], 1.0)
    # ... and the bent-down last bone carries them rigidly.
    q = Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix()
    deformed = rest.copy()
    deformed[0, -1] = rest[0, -2] + q @ (rest[0, -1] - rest[0, -2])
    b2 = bone_transforms(rest, deformed)
    out = blend(member, np.array([0]), idx, w, b2)
    np.testing.assert_allclose(out[0, far], (member[0, far] - rest[0, -2]) @ q.T + rest[0, -2],
                               atol=1e-9)


def test_roots_stay_and_the_correction_fades_over_20_mm():
    x = np.stack([np.zeros(41), -np.arange(41.0), np.zeros(41)], axis=1)[None]  # 1 mm steps
    moved = x + [0.0, 0.0, 4.0]
    out = pin_roots(x, moved, fade_mm=20.0)
    np.testing.assert_array_equal(out[0, 0], x[0, 0])
    np.testing.assert_allclose(out[0, 10, 2], 2.0)  # half-way through the fade
    np.testing.assert_allclose(out[0, 20:], moved[0, 20:])
    only_root = pin_roots(x, moved, fade_mm=0.0)
    np.testing.assert_array_equal(only_root[0, 0], x[0, 0])
    np.testing.assert_allclose(only_root[0, 1:], moved[0, 1:])


def test_blend_keeps_a_cluster_coherent_where_offset_transfer_does_not():
    # Paper Figure 7: turn a centre strand by 90° about its root. LBS turns the members'
    # offsets with it; offset transfer keeps them fixed in the world, so a member beside a
    # hanging guide ends up lying along the now horizontal guide.
    rest = np.stack([10 * np.sin(2 * S), -150 * S, 8 * S * S], axis=-1)[None]  # hanging
    member = rest + [5.0, 0.0, 0.0]
    q = Rotation.from_rotvec([0.0, 0.0, np.pi / 2]).as_matrix()
    deformed = (rest - rest[:, :1]) @ q.T + rest[:, :1]
    lbs = skin(member, np.array([0]), rest, deformed, fade_mm=0.0)
    naive = offset_transfer(member, np.array([0]), rest, deformed)
    offset_lbs = lbs[0, 50] - deformed[0, 50]
    offset_naive = naive[0, 50] - deformed[0, 50]
    np.testing.assert_allclose(offset_lbs, q @ [5.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(offset_naive, [5.0, 0.0, 0.0], atol=1e-6)
    # Across the guide before; LBS keeps it across, offset transfer turns it along the guide
    # (the member lies on the guide's line).
    along_rest = np.array([5.0, 0.0, 0.0]) @ edge_tangents(rest)[0, 50]
    tangent = edge_tangents(deformed)[0, 50]
    assert abs(along_rest) < 0.5
    assert offset_lbs @ tangent == pytest.approx(along_rest, abs=1e-6)
    assert abs(offset_naive @ tangent) > 4.9


@pytest.mark.parametrize("scale_length", [False, True])
def test_the_centre_itself_maps_onto_the_deformed_centre(scale_length):
    rest = _centres()[:1]
    # Bend and stretch it: a non-uniform stretch (±30 %) plus a turn of the lower part.
    stretch = 1.0 + 0.3 * np.sin(6 * S)
    d = np.diff(rest[0], axis=0) * stretch[1:, None]
    q = Rotation.from_rotvec([0.4, 0.0, 0.3]).as_matrix()
    d[50:] = d[50:] @ q.T
    deformed = (rest[0, 0] + np.concatenate([[np.zeros(3)], np.cumsum(d, axis=0)]))[None]
    out = skin(rest, np.array([0]), rest, deformed, scale_length=scale_length)
    err = np.linalg.norm(out[0] - deformed[0], axis=-1)
    assert err.max() < (0.3 if scale_length else 1.0)  # sub-millimetre (§9.5)


def test_float32_members_stay_float32():
    rest = _centres()
    members, labels = _members(rest)
    out = skin(members.astype(np.float32), labels, rest, rest @ _random_rotation(3)[0].T)
    assert out.dtype == np.float32 and out.shape == members.shape


def test_bad_labels_and_shapes_are_refused():
    rest = _centres()
    members, labels = _members(rest)
    with pytest.raises(ValueError, match="labels"):
        skin(members, labels + 5, rest, rest)
    with pytest.raises(ValueError, match="labels"):
        skin(members, labels[:3], rest, rest)
    with pytest.raises(ValueError, match="same C"):
        skin(members, labels, rest, rest[:1])


def _hanging(length=200.0):
    """A straight strand hanging from the origin (1, 100, 3) mm."""
    return np.stack([0 * S, -length * S, 0 * S], axis=-1)[None]


def _curled(rest, radius=3.0, turns=10.0):
    """The strand with a curl of ``radius`` mm about it (its x-z offset circles ``turns``
    times), growing in from the root so the root stays put."""
    phase = 2 * np.pi * turns * S
    ramp = np.clip(S / 0.1, 0.0, 1.0)
    curl = radius * ramp[:, None] * np.stack([np.cos(phase), 0 * S, np.sin(phase)], -1)
    return rest + curl


def test_cluster_rigid_motions_recover_a_known_motion_and_see_curls_as_none():
    rest = _centres()
    q = Rotation.random(2, random_state=3).as_matrix()
    shift = np.array([[5.0, -3.0, 2.0], [0.0, 10.0, 0.0]])
    moved = np.einsum("cij,cnj->cni", q, rest) + shift[:, None]
    r, t = cluster_rigid_motions(rest, moved)
    np.testing.assert_allclose(r, q, atol=1e-9)
    np.testing.assert_allclose(t, shift, atol=1e-6)
    r, _ = cluster_rigid_motions(_hanging(), _curled(_hanging()))
    angle = np.degrees(Rotation.from_matrix(r[0]).magnitude())
    assert angle < 1.0  # six turns of a 3 mm curl along 200 mm: no rigid turn


def test_limited_swing_keeps_a_member_beside_a_curling_guide_within_twice_the_curl():
    # A member 20 mm beside a straight centre strand whose guide gains a 3 mm curl. LBS turns
    # the member about each curling bone and swings it around a circle of its own distance;
    # the limited swing keeps it within |δ| of the guide's own curl displacement, so it
    # moves at most twice the curl's 3 mm (and the cluster's rigid part, here under 0.5 mm).
    rest = _hanging()
    deformed = _curled(rest)
    member = rest + [20.0, 0.0, 0.0]
    free = skin(member, np.array([0]), rest, deformed, swing="free", fade_mm=0.0)
    limited = skin(member, np.array([0]), rest, deformed, fade_mm=0.0)
    assert np.linalg.norm(free - member, axis=-1).max() > 3 * 3.0
    moved = np.linalg.norm(limited - member, axis=-1)
    assert moved.max() <= 2 * 3.0 + 0.5
    assert moved.max() > 3.0  # it still curls: at least as much as the guide


def test_limited_swing_leaves_rigid_motions_and_bends_as_lbs_gives_them():
    rest = _centres()
    members, labels = _members(rest)
    q = Rotation.random(2, random_state=4).as_matrix()
    moved = np.einsum("cij,cnj->cni", q, rest) + [3.0, -4.0, 5.0]
    free = skin(members, labels, rest, moved, swing="free")
    np.testing.assert_allclose(skin(members, labels, rest, moved), free, atol=1e-6)
    # A bend: the lower half of a hanging strand turned by 60° about its midpoint. Members
    # 5 mm from it follow the bend; its displacement grows with the distance from the bend,
    # so the limit takes at most a few millimetres near the bend and nothing further down.
    rest = _hanging()
    turn = Rotation.from_rotvec([0.0, 0.0, np.pi / 3]).as_matrix()
    bent = rest.copy()
    bent[0, 50:] = (rest[0, 50:] - rest[0, 50]) @ turn.T + rest[0, 50]
    member = rest + [5.0, 0.0, 0.0]
    free = skin(member, np.array([0]), rest, bent, swing="free")
    limited = skin(member, np.array([0]), rest, bent)
    gap = np.linalg.norm(limited - free, axis=-1)[0]
    assert gap.max() < 5.0 and gap[70:].max() < 1e-6
    assert np.linalg.norm(limited[0, -1] - bent[0, -1]) < 7.0  # still beside the bent tip


def test_limit_swing_pulls_an_excess_back_onto_the_allowed_distance():
    rest = _hanging()
    deformed = rest + [0.0, 0.0, 2.0]  # a pure translation: δ = 0 after the rigid motion
    member = rest + [4.0, 0.0, 0.0]
    skinned = member + [0.0, 0.0, 2.0] + [0.0, 0.0, 3.0]  # 3 mm off the rigid motion
    out = limit_swing(member, np.array([0]), rest, deformed, skinned)
    np.testing.assert_allclose(out, member + [0.0, 0.0, 2.0], atol=1e-9)


def test_an_unknown_swing_is_refused():
    rest = _hanging()
    with pytest.raises(ValueError, match="swing"):
        skin(rest, np.array([0]), rest, rest, swing="loose")
