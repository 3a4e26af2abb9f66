"""Hair cards -> strands (ALGORITHMS §1.2) on synthetic cards with known answers."""

import numpy as np
import pytest

from hairgraph.hair.cards import cards_to_strands, resample_spacing, strand_lengths


def grid(nu: int, nv: int):
    """UVs (nu*nv, 2) of a regular grid on [0, 1]^2 and its triangles (2 per cell)."""
    u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv), indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return uv, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def ends(points, counts):
    off = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return points[off], points[off + counts - 1]


def flat_card(nu=3, nv=21):
    """10 mm wide (x) x 100 mm long (y) card; v = y / 100, so the root (top, y = 100) is v = 1."""
    uv, faces = grid(nu, nv)
    verts = np.stack([uv[:, 0] * 10, uv[:, 1] * 100, np.zeros(len(uv))], axis=1)
    return verts, faces, uv


def check_spacing(points, counts, step=1.0):
    seg = np.linalg.norm(np.diff(points.astype(np.float64), axis=0), axis=1)
    owner = np.repeat(np.arange(counts.size), counts)
    inner = seg[owner[1:] == owner[:-1]]
    assert inner.max() <= step + 1e-4


@pytest.mark.parametrize("with_uvs", [True, False])
def test_flat_card_gives_ten_root_to_tip_strands(with_uvs):
    verts, faces, uv = flat_card()
    points, counts = cards_to_strands(verts, faces, uv if with_uvs else None)
    assert points.dtype == np.float32 and counts.dtype == np.int32
    assert counts.size == 10
    np.testing.assert_allclose(strand_lengths(points, counts), 100.0, atol=1e-3)
    root, tip = ends(points, counts)
    np.testing.assert_allclose(root[:, 1], 100.0, atol=1e-4)  # larger y is the root
    np.testing.assert_allclose(tip[:, 1], 0.0, atol=1e-4)
    np.testing.assert_allclose(np.sort(root[:, 0]), np.arange(10) + 0.5, atol=1e-4)
    np.testing.assert_allclose(points[:, 2], 0.0, atol=1e-6)
    # each strand runs straight down the card: constant x
    owner = np.repeat(np.arange(counts.size), counts)
    np.testing.assert_allclose(points[:, 0], root[owner, 0], atol=1e-4)
    check_spacing(points, counts)


def test_uv_axes_swapped_still_follow_the_long_3d_axis():
    verts, faces, uv = flat_card()
    points, counts = cards_to_strands(verts, faces, uv[:, ::-1].copy())
    assert counts.size == 10
    root, tip = ends(points, counts)
    np.testing.assert_allclose(root[:, 1] - tip[:, 1], 100.0, atol=1e-3)


def test_root_distance_picks_the_root_end():
    verts, faces, uv = flat_card()
    points, counts = cards_to_strands(verts, faces, uv, root_distance=lambda p: p[:, 1])
    root, tip = ends(points, counts)
    np.testing.assert_allclose(root[:, 1], 0.0, atol=1e-4)
    np.testing.assert_allclose(tip[:, 1], 100.0, atol=1e-4)


def test_spacing_sets_the_number_of_strands():
    verts, faces, uv = flat_card()
    assert cards_to_strands(verts, faces, uv, spacing_mm=2.0)[1].size == 5
    assert cards_to_strands(verts, faces, uv, spacing_mm=50.0)[1].size == 1  # N_w >= 1


@pytest.mark.parametrize("with_uvs", [True, False])
def test_card_bent_along_its_length(with_uvs):
    """A quarter-cylinder card: 100 mm arc from the top (y = R) round to the front (z = R)."""
    uv, faces = grid(3, 41)
    radius = 100 / (np.pi / 2)
    theta = uv[:, 1] * np.pi / 2
    verts = np.stack([uv[:, 0] * 10, radius * np.cos(theta), radius * np.sin(theta)], axis=1)
    points, counts = cards_to_strands(verts, faces, uv if with_uvs else None)
    assert counts.size == 10
    chord_factor = np.sin(np.pi / 160) / (np.pi / 160)  # the 40-segment polygon is shorter
    lengths = strand_lengths(points, counts)
    assert np.all(lengths <= 100 * chord_factor + 1e-4)  # resampling cuts polygon corners
    np.testing.assert_allclose(lengths, 100 * chord_factor, atol=0.02)
    root, tip = ends(points, counts)
    np.testing.assert_allclose(root[:, 1:], [[radius, 0.0]] * 10, atol=1e-3)
    np.testing.assert_allclose(tip[:, 1:], [[0.0, radius]] * 10, atol=1e-3)
    # points stay on the cylinder
    np.testing.assert_allclose(np.hypot(points[:, 1], points[:, 2]), radius, atol=0.05)


@pytest.mark.parametrize("with_uvs", [True, False])
def test_card_curled_across_its_width(with_uvs):
    """Width curls 2 rad round a 5 mm cylinder along y: the 3D width is the 10 mm arc."""
    uv, faces = grid(21, 11)
    phi = uv[:, 0] * 2.0
    verts = np.stack([5 * np.sin(phi), uv[:, 1] * 100, 5 * (1 - np.cos(phi))], axis=1)
    points, counts = cards_to_strands(verts, faces, uv if with_uvs else None)
    assert counts.size == 10
    np.testing.assert_allclose(strand_lengths(points, counts), 100.0, atol=1e-3)
    root, tip = ends(points, counts)
    np.testing.assert_allclose(root[:, 1], 100.0, atol=1e-4)
    np.testing.assert_allclose(tip[:, 1], 0.0, atol=1e-4)
    # strands lie on the curled surface, spread over the whole width
    radial = np.hypot(points[:, 0], points[:, 2] - 5)
    np.testing.assert_allclose(radial, 5.0, atol=0.05)
    angle = np.arctan2(root[:, 0], 5 - root[:, 2])
    assert angle.min() < 0.2 and angle.max() > 1.8


def test_uv_hole_splits_strands_and_drops_short_fragments():
    verts, faces, uv = flat_card(nu=3, nv=101)  # columns at x = 0, 5, 10; rows every 1 mm
    centre = verts[faces].mean(axis=1)
    # holes in the left half (the card stays connected): y in 40..50, and 97..98, which
    # leaves a 2 mm piece at the top of the left strands that must be dropped
    in_hole = ((centre[:, 1] > 40) & (centre[:, 1] < 50)) | (
        (centre[:, 1] > 97) & (centre[:, 1] < 98)
    )
    keep = ~(in_hole & (centre[:, 0] < 5))
    points, counts = cards_to_strands(verts, faces[keep], uv)
    lengths = strand_lengths(points, counts)
    assert counts.size == 15
    # 200 samples along the card: a hole's edge is found to within one sample (100/199 mm)
    step = 100 / 199 + 1e-4
    expected = np.array([40.0] * 5 + [47.0] * 5 + [100.0] * 5)
    assert np.all(np.sort(lengths) <= expected + 1e-4)
    assert np.all(np.sort(lengths) >= expected - 2 * step)
    root, _ = ends(points, counts)
    split = lengths < 99
    assert np.all(root[split, 0] < 5) and np.all(root[~split, 0] > 5)
    tops = np.sort(root[split, 1])
    np.testing.assert_allclose(tops, [40.0] * 5 + [97.0] * 5, atol=step)


def test_disconnected_cards_and_groups_are_separate_wisps():
    verts, faces, uv = flat_card()
    narrow = verts * [0.4, 1, 1] + [50, 0, 0]  # a 4 mm card beside the 10 mm one
    both = np.concatenate([verts, narrow])
    tris = np.concatenate([faces, faces + len(verts)])
    points, counts = cards_to_strands(both, tris, np.concatenate([uv, uv]))
    assert counts.size == 14
    # the same card split into two groups along x = 5 gives two 5 mm wisps: 5 + 5 strands
    uv2, faces2 = grid(3, 21)
    verts2 = np.stack([uv2[:, 0] * 10, uv2[:, 1] * 100, np.zeros(len(uv2))], axis=1)
    group = (verts2[faces2].mean(axis=1)[:, 0] > 5).astype(int)
    points, counts = cards_to_strands(verts2, faces2, uv2, groups=group)
    assert counts.size == 10
    root, _ = ends(points, counts)
    np.testing.assert_allclose(np.sort(root[:, 0]), np.arange(10) + 0.5, atol=1e-4)


def test_face_uv_indices_with_separate_uv_table():
    verts, faces, uv = flat_card()
    # unwelded UVs: one uv row per face corner
    corner_uv = uv[faces].reshape(-1, 2)
    face_uvs = np.arange(faces.size).reshape(-1, 3)
    points, counts = cards_to_strands(verts, faces, corner_uv, face_uvs=face_uvs)
    assert counts.size == 10
    np.testing.assert_allclose(strand_lengths(points, counts), 100.0, atol=1e-3)


def test_empty_and_invalid_meshes():
    points, counts = cards_to_strands(np.zeros((0, 3)), np.zeros((0, 3), int))
    assert points.shape == (0, 3) and counts.shape == (0,)
    verts, faces, uv = flat_card()
    with pytest.raises(ValueError, match="face vertex index"):
        cards_to_strands(verts, faces + 1000)
    with pytest.raises(ValueError, match="uvs"):
        cards_to_strands(verts, faces, uv[:5])


def test_resample_spacing_keeps_ends_and_bounds_spacing():
    t = np.linspace(0, 1, 7)[:, None]
    a = np.concatenate([t * [30, 0, 0], t * [0, 2.5, 0] + [5, 5, 5]])
    counts = np.array([7, 7])
    lengths = strand_lengths(a, counts)
    np.testing.assert_allclose(lengths, [30.0, 2.5])
    out, n = resample_spacing(a, counts, lengths, 1.0)
    assert n.tolist() == [31, 4]
    root, tip = ends(out, n)
    np.testing.assert_allclose(root, a[[0, 7]], atol=1e-6)
    np.testing.assert_allclose(tip, a[[6, 13]], atol=1e-6)
    check_spacing(out, n)
