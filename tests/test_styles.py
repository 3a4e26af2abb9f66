"""Tests of the procedural hairstyle generator (hairgraph.hair.styles)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hairgraph.hair.head import body_sdf, build_standard_head, head_sdf_grid
from hairgraph.hair.roots import scalp_roots
from hairgraph.hair.styles import (
    CATALOGUE,
    FRINGES,
    GATHERS,
    PARTINGS,
    GeneratedStyle,
    StyleParams,
    generate_style,
    region_weights,
    style_names,
    tie_points,
)

ROOTS = 1000


@pytest.fixture(scope="module")
def setup():
    head = build_standard_head()
    sdf = head_sdf_grid(head, spacing_mm=2.0, pad_mm=40.0)
    roots = scalp_roots(head, count=ROOTS, seed=0)
    return head, sdf, roots


@pytest.fixture(scope="module")
def grown(setup):
    """Every catalogue style grown once on the small root set."""
    head, sdf, roots = setup
    return {name: generate_style(p, head, roots, sdf) for name, p in CATALOGUE.items()}


def _median_length(res: GeneratedStyle) -> float:
    return float(np.median(res.length_mm[res.valid]))


def _turning_per_mm(res: GeneratedStyle) -> float:
    """Mean total turning angle (rad) per mm of strand over the valid strands."""
    x = res.points[res.valid].astype(np.float64)
    e = np.diff(x, axis=1)
    n = np.linalg.norm(e, axis=2)
    t = e / np.maximum(n, 1e-9)[..., None]
    cosang = np.clip(np.einsum("sik,sik->si", t[:, 1:], t[:, :-1]), -1.0, 1.0)
    turn = np.arccos(cosang).sum(axis=1)
    return float(np.mean(turn / np.maximum(n.sum(axis=1), 1e-9)))


# ---------------------------------------------------------------------------------------------
# Catalogue.
# ---------------------------------------------------------------------------------------------


def test_catalogue_has_64_distinct_named_styles():
    assert len(CATALOGUE) >= 64
    assert style_names() == list(CATALOGUE)
    for name, p in CATALOGUE.items():
        assert p.name == name
    shapes = {tuple(sorted((k, v) for k, v in p.to_dict().items() if k not in ("name", "seed")))
              for p in CATALOGUE.values()}
    assert len(shapes) == len(CATALOGUE), "two catalogue styles share every parameter"
    assert len({p.seed for p in CATALOGUE.values()}) == len(CATALOGUE)


def test_catalogue_covers_the_axes():
    cat = list(CATALOGUE.values())
    assert {p.parting for p in cat} == set(PARTINGS)
    assert {p.fringe for p in cat} == set(FRINGES)
    assert {p.gather for p in cat} == set(GATHERS)
    radius = np.array([p.curl_radius_mm for p in cat])
    pitch = np.array([p.curl_pitch_mm for p in cat])
    assert (radius == 0).sum() >= 10  # straight
    assert ((radius >= 3) & (radius <= 8) & (pitch >= 40) & (pitch <= 80)).sum() >= 4  # wavy
    assert ((radius >= 5) & (radius <= 12) & (pitch >= 15) & (pitch <= 30)).sum() >= 4  # curly
    assert ((radius >= 2) & (radius <= 5) & (pitch >= 5) & (pitch <= 10)).sum() >= 3  # coily
    assert any(p.undercut_y_mm is not None for p in cat)
    assert any(p.mohawk_halfwidth_mm is not None for p in cat)
    assert any(p.receding_mm > 0 for p in cat)
    assert any(p.shaved_side is not None for p in cat)
    # asymmetric styles, so that mirroring adds new examples
    assert sum(p.parting in ("left", "right") for p in cat) >= 8
    assert any(p.fringe == "side_swept" for p in cat)
    assert any(p.hem_tilt != 0 for p in cat)
    assert any(p.gather == "ponytail_side" for p in cat)


def test_params_round_trip_and_validation():
    p = CATALOGUE["bob_chin_fringe_wavy"]
    assert StyleParams.from_dict(p.to_dict()) == p
    with pytest.raises(ValueError, match="parting"):
        StyleParams(parting="zigzag")
    with pytest.raises(ValueError, match="gather"):
        StyleParams(gather="braid")
    with pytest.raises(ValueError, match="unknown"):
        StyleParams.from_dict({"length_mm": 10.0, "colour": "red"})


def test_region_weights_partition_of_unity_and_symmetric(setup):
    _, _, roots = setup
    pos = np.asarray(roots.positions, dtype=np.float64)
    w = region_weights(pos)
    total = sum(w.values())
    np.testing.assert_allclose(total, 1.0, atol=1e-9)
    wm = region_weights(pos[roots.mirror] * np.array([-1.0, 1.0, 1.0]))
    for k in w:
        np.testing.assert_allclose(w[k], wm[k], atol=1e-9)
    # the fringe region is at the front, the nape at the back and low
    assert pos[w["fringe"] > 0.5, 2].min() > 30.0
    assert pos[w["nape"] > 0.5, 2].max() < -30.0


# ---------------------------------------------------------------------------------------------
# Every style: geometry invariants.
# ---------------------------------------------------------------------------------------------


def test_output_layout(setup, grown):
    _, _, roots = setup
    for name, res in grown.items():
        assert res.points.shape == (ROOTS, 100, 3), name
        assert res.points.dtype == np.float32
        assert res.valid.shape == (ROOTS,) and res.valid.dtype == bool
        assert res.length_mm.shape == (ROOTS,)
        assert res.params == CATALOGUE[name].to_dict()
        assert res.valid.sum() > 100, name
        assert np.isfinite(res.points).all(), name


def test_roots_are_the_given_roots(setup, grown):
    _, _, roots = setup
    pos = np.asarray(roots.positions, dtype=np.float32)
    for name, res in grown.items():
        np.testing.assert_array_equal(res.points[:, 0], pos, err_msg=name)
        bald = ~res.valid
        assert np.all(res.length_mm[bald] == 0), name
        np.testing.assert_array_equal(
            res.points[bald], np.repeat(pos[bald, None], 100, axis=1), err_msg=name
        )
        assert np.all(res.length_mm[res.valid] > 0.5), name


def test_no_point_inside_the_head(setup, grown):
    """Done criterion: SDF > 0 on every strand point of every catalogue style (the root itself
    lies on the scalp, SDF = 0 up to the grid's accuracy, and is checked to be on it)."""
    _, sdf, roots = setup
    d_root, _ = sdf.sample(roots.positions)
    assert np.abs(d_root).max() < sdf.spacing
    worst = {}
    for name, res in grown.items():
        pts = res.points[res.valid, 1:].reshape(-1, 3)
        d, _ = sdf.sample(pts)
        worst[name] = float(d.min())
    inside = {k: v for k, v in worst.items() if v <= 0.0}
    assert not inside, f"points inside the head: {inside}"
    assert min(worst.values()) > 0.3  # the generator keeps ~0.5 mm of clearance


def test_no_point_inside_the_body(grown):
    worst = {}
    for name, res in grown.items():
        pts = res.points[res.valid, 1:].reshape(-1, 3)
        worst[name] = float(body_sdf(pts).min())
    inside = {k: v for k, v in worst.items() if v <= 0.0}
    assert not inside, f"points inside the body: {inside}"


def test_strands_are_smooth_and_evenly_sampled(grown):
    """No teleports or collision kinks: past the root segment, no segment is more than 5x a
    strand's median spacing; the root segment itself is at most ~1 mm (a tiny lift-off)."""
    for name, res in grown.items():
        x = res.points[res.valid].astype(np.float64)
        seg = np.linalg.norm(np.diff(x, axis=1), axis=2)
        med = np.median(seg, axis=1)
        assert (seg[:, 1:].max(axis=1) <= 5.0 * med + 1e-6).all(), name
        assert (seg[:, 0] <= np.maximum(5.0 * med, 1.2)).all(), name


def test_no_hair_in_front_of_the_eyes(grown):
    """Fringes stop above the brows and loose hair falls beside the face."""
    for name, res in grown.items():
        p = res.points[res.valid].reshape(-1, 3)
        eye = (np.abs(p[:, 0]) > 16) & (np.abs(p[:, 0]) < 44) & (p[:, 1] > 5) & (p[:, 1] < 28)
        eye &= p[:, 2] > 75
        assert eye.sum() == 0, f"{name}: {eye.sum()} points in front of the eyes"


def test_long_hair_drapes_over_the_shoulders(grown):
    res = grown["waist_straight"]
    tips = res.points[res.valid, -1]
    assert np.median(tips[:, 1]) < -450.0  # it reaches down the back
    # strands reaching the shoulders rest on them: behind and in front of the torso
    low = tips[tips[:, 1] < -300]
    assert (low[:, 2] < -60).sum() > 0.3 * len(low)
    assert body_sdf(res.points[res.valid, 1:].reshape(-1, 3)).min() > 0


# ---------------------------------------------------------------------------------------------
# Determinism.
# ---------------------------------------------------------------------------------------------


def test_every_style_is_deterministic(setup, grown):
    head, sdf, roots = setup
    for name, p in CATALOGUE.items():
        again = generate_style(p, head, roots, sdf)
        np.testing.assert_array_equal(again.points, grown[name].points, err_msg=name)
        np.testing.assert_array_equal(again.valid, grown[name].valid, err_msg=name)


@pytest.mark.parametrize(
    "name", ["crew_cut", "bob_chin_fringe_wavy", "long_curly", "ponytail_high", "afro", "bun_low"]
)
def test_a_different_seed_gives_a_different_style(setup, grown, name):
    head, sdf, roots = setup
    other = generate_style(dataclasses.replace(CATALOGUE[name], seed=12345), head, roots, sdf)
    base = grown[name]
    both = other.valid & base.valid
    moved = np.linalg.norm(other.points[both] - base.points[both], axis=2).max(axis=1)
    assert np.median(moved) > 0.05
    # ... but the same haircut: median length within 15 %
    assert abs(_median_length(other) - _median_length(base)) < 0.15 * _median_length(base)


# ---------------------------------------------------------------------------------------------
# Style semantics.
# ---------------------------------------------------------------------------------------------


def test_length_ordering(grown):
    order = ["buzz_cut", "crew_cut", "bob_chin", "shoulder_straight_centre", "waist_straight"]
    med = [_median_length(grown[n]) for n in order]
    table = dict(zip(order, med, strict=True))
    assert all(a < b for a, b in zip(med, med[1:], strict=False)), table
    assert med[0] < 8.0 and med[-1] > 500.0


def test_hard_regions_grow_nothing(setup, grown):
    _, _, roots = setup
    pos = np.asarray(roots.positions, dtype=np.float64)
    x, y = pos[:, 0], pos[:, 1]
    for name in ("undercut_long_top", "undercut_slick_back", "undercut_side_part"):
        cut = CATALOGUE[name].undercut_y_mm
        v = grown[name].valid
        assert not v[y < cut].any(), name  # no valid root on the lower sides and back
        assert v[y > cut + 1.0].all(), name
    half = CATALOGUE["mohawk_strip"].mohawk_halfwidth_mm
    v = grown["mohawk_strip"].valid
    np.testing.assert_array_equal(v, np.abs(x) <= half)
    p = CATALOGUE["shaved_side_long"]
    v = grown["shaved_side_long"].valid
    shaved = (-x > 12.0) & (y < p.shave_y_mm)
    assert not v[shaved].any()
    assert v[(x > 12.0) & (y < p.shave_y_mm)].all()  # the other side keeps its hair
    # a receding hairline: the front hairline moves back, the back of the head keeps its hair
    full, rec = grown["crew_cut"].valid, grown["receding_short"].valid
    front = (np.abs(x) < 15.0) & (pos[:, 2] > 0)
    assert pos[front & rec, 2].max() < pos[front & full, 2].max() - 8.0
    assert rec[pos[:, 2] < -40].all()


def test_curly_styles_turn_more_than_straight_ones(grown):
    straight = max(_turning_per_mm(grown[n]) for n in ("long_straight_centre", "bob_chin"))
    for n in ("long_curly", "ringlets", "shoulder_curly", "afro", "coily_short"):
        assert _turning_per_mm(grown[n]) > 3.0 * straight, n
    wavy = _turning_per_mm(grown["long_wavy_centre"])
    assert straight < wavy < _turning_per_mm(grown["long_curly"])
    assert _turning_per_mm(grown["afro"]) > _turning_per_mm(grown["long_curly"])


def test_ponytail_strands_converge_at_the_tie(setup, grown):
    _, _, roots = setup
    for name in ("ponytail_high", "ponytail_low", "bun_top"):
        res = grown[name]
        (tie,) = tie_points(CATALOGUE[name], roots)
        pos = np.asarray(roots.positions)
        # strands from the back and the top of the head
        sel = res.valid & ((pos[:, 2] < -20) | (pos[:, 1] > 100))
        gap = np.linalg.norm(res.points[sel] - tie, axis=2).min(axis=1)
        assert np.mean(gap < 16.0) > 0.97, name
    # the tail is a bundle: tips of a ponytail are far less spread than loose long hair
    tails = grown["ponytail_high"].points[grown["ponytail_high"].valid, -1]
    loose = grown["long_straight_centre"].points[grown["long_straight_centre"].valid, -1]
    assert np.std(tails[:, 0]) < 0.4 * np.std(loose[:, 0])
    two = tie_points(CATALOGUE["pigtails"], roots)
    assert two.shape == (2, 3) and two[0, 0] < 0 < two[1, 0]
    np.testing.assert_allclose(two[0] * np.array([-1.0, 1.0, 1.0]), two[1], atol=1e-6)
    assert tie_points(CATALOGUE["bob_chin"], roots).shape == (0, 3)


def test_parting_combs_hair_away_from_the_part(setup, grown):
    _, _, roots = setup
    pos = np.asarray(roots.positions, dtype=np.float64)
    top = (pos[:, 1] > 105) & (pos[:, 2] > -10)
    for name, xp in (("long_straight_centre", 0.0), ("long_straight_side_part", 36.0)):
        res = grown[name]
        # where each strand is after its first 25 mm
        seg = np.linalg.norm(np.diff(res.points, axis=1), axis=2)
        arc = np.concatenate([np.zeros((len(seg), 1)), np.cumsum(seg, axis=1)], axis=1)
        j = np.argmax(arc > 25.0, axis=1)
        dx = res.points[np.arange(len(j)), j, 0] - pos[:, 0]
        left = top & res.valid & (pos[:, 0] < xp - 8.0)
        right = top & res.valid & (pos[:, 0] > xp + 8.0)
        assert np.mean(dx[left] < 0) > 0.9, name
        assert np.mean(dx[right] > 0) > 0.9, name


def test_asymmetric_styles_are_asymmetric(grown):
    def mean_x(name):
        res = grown[name]
        return float(res.points[res.valid].reshape(-1, 3)[:, 0].mean())

    for name in ("bob_chin", "long_straight_centre", "afro", "ponytail_high"):
        assert abs(mean_x(name)) < 3.0, name
    for name in ("bob_asymmetric", "long_side_swept_fringe", "ponytail_side", "shaved_side_long"):
        assert abs(mean_x(name)) > 5.0, name


def test_bad_arguments(setup):
    head, sdf, roots = setup
    with pytest.raises(ValueError):
        generate_style(CATALOGUE["buzz_cut"], head, roots, sdf, samples=1)
    with pytest.raises(ValueError):
        generate_style({"length_mm": 3.0}, head, roots, sdf)
    with pytest.raises(ValueError):
        generate_style(CATALOGUE["buzz_cut"], head, (np.zeros((0, 3)), np.zeros((0, 3))), sdf)
