"""Tests for hairgraph.hair.cut: cutting strands to a hair mask and random length variation,
with known answers on straight strands in front of a weak-perspective camera."""

import numpy as np
import pytest

from hairgraph.hair.camera import R0, WeakPerspectiveCamera
from hairgraph.hair.cut import (
    CutError,
    cut_to_mask,
    first_cut_index,
    mask_signed_distance,
    vary_lengths,
)
from hairgraph.hair.resample import arc_lengths

W = H = 512
SCALE = 2.0  # px per mm
# u = 2 x + 256, v = -2 y + 256, depth = 1000 - z (frame H, y up, z toward the camera).
CAM = WeakPerspectiveCamera(R0, [0.0, 0.0, 1000.0], SCALE, W / 2, H / 2, W, H)
UPPER = np.zeros((H, W), bool)
UPPER[: H // 2] = True  # rows 0..255: the continuous edge is at v = 255.5


def v_of(y):
    return -SCALE * np.asarray(y) + H / 2


def y_of(v):
    return (H / 2 - np.asarray(v)) / SCALE


def vertical_strands(xs, v_root, v_tip, n=100, z=0.0):
    """Straight strands at x = xs (mm) from image row v_root to v_tip (px), float32."""
    t = np.linspace(0.0, 1.0, n)
    y = y_of(v_root + t * (v_tip - v_root))
    pts = np.zeros((len(xs), n, 3), np.float32)
    pts[:, :, 0] = np.asarray(xs)[:, None]
    pts[:, :, 1] = y[None, :]
    pts[:, :, 2] = z
    return pts


def tip_v(points):
    return CAM.project(points[:, -1])[0][:, 1]


def assert_uniform(points, rtol=1e-3):
    seg = np.linalg.norm(np.diff(points.astype(np.float64), axis=1), axis=2)
    mean = np.broadcast_to(seg.mean(axis=1, keepdims=True), seg.shape)
    np.testing.assert_allclose(seg, mean, rtol=rtol, atol=1e-4)


# --------------------------------------------------------------------------------------------
# Cut
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("tol", [0.0, 3.0, 5.5])
def test_cut_at_dilated_mask_edge(tol):
    xs = np.linspace(-100, 100, 21)
    pts = vertical_strands(xs, 40.0, 450.0)
    valid = np.ones(len(xs), bool)
    out, val, rep = cut_to_mask(pts, valid, CAM, UPPER, tolerance_px=tol)
    assert out.shape == pts.shape and out.dtype == np.float32
    assert val.all()
    # The signed distance is exact for a half-plane: the dilated edge is at 255.5 + tol.
    edge = 255.5 + tol
    np.testing.assert_allclose(tip_v(out), edge, atol=0.1)
    assert np.all(np.abs(tip_v(out) - 255.5) <= tol + 0.5 + 0.1)
    np.testing.assert_array_equal(out[:, 0], pts[:, 0])  # roots kept exactly
    assert_uniform(out)
    assert rep.strands == rep.cut == len(xs) and rep.dropped == 0
    assert rep.mean_length_before_mm == pytest.approx((450 - 40) / SCALE, rel=1e-5)
    assert rep.mean_length_after_mm == pytest.approx((edge - 40) / SCALE, abs=0.06)


def test_strands_inside_are_bit_identical_and_invalid_ones_ignored():
    inside = vertical_strands(np.linspace(-50, 50, 5), 30.0, 250.0)
    outside = vertical_strands([0.0, 10.0], 30.0, 450.0)
    pts = np.concatenate([inside, outside])
    pts[:3] += np.random.default_rng(0).normal(0, 0.3, pts[:3].shape).astype(np.float32)
    valid = np.array([True] * 6 + [False])
    out, val, rep = cut_to_mask(pts, valid, CAM, UPPER)
    assert np.array_equal(out[:5], pts[:5])
    assert np.array_equal(out[6], pts[6]) and not val[6]  # invalid: passed through
    assert tip_v(out[5:6])[0] == pytest.approx(258.5, abs=0.1)
    assert rep.strands == 6 and rep.cut == 1


def test_hidden_strands_kept_unless_cut_hidden():
    xs = np.linspace(-60, 60, 7)
    front = vertical_strands(xs, 40.0, 450.0, z=50.0)  # depth 950
    back = vertical_strands(xs, 40.0, 450.0, z=-100.0)  # depth 1100
    pts = np.concatenate([front, back])
    valid = np.ones(len(pts), bool)
    zbuf = np.full((H, W), 1000.0, np.float32)  # a "head" covering the whole image
    out, val, rep = cut_to_mask(pts, valid, CAM, UPPER, occluder_depth=zbuf, cut_hidden=False)
    assert np.array_equal(out[7:], back)
    np.testing.assert_allclose(tip_v(out[:7]), 258.5, atol=0.1)
    assert rep.cut == 7 and val.all()
    out, val, rep = cut_to_mask(pts, valid, CAM, UPPER, occluder_depth=zbuf, cut_hidden=True)
    np.testing.assert_allclose(tip_v(out), 258.5, atol=0.1)
    assert rep.cut == 14
    # Without an occluder nothing is hidden.
    out2, _, _ = cut_to_mask(pts, valid, CAM, UPPER, cut_hidden=False)
    np.testing.assert_array_equal(out2, out)


def test_partly_hidden_strand_cut_where_it_comes_out():
    """Behind the head down to row 300, then visible below it: cut at row 300, not 258.5."""
    pts = vertical_strands([0.0], 40.0, 450.0, z=-100.0)
    zbuf = np.full((H, W), np.inf, np.float32)
    zbuf[:300] = 1000.0  # the head covers rows 0..299; the crossing is at row 299.5
    out, _, _ = cut_to_mask(pts, np.ones(1, bool), CAM, UPPER, occluder_depth=zbuf)
    assert tip_v(out)[0] == pytest.approx(299.5, abs=0.1)


def gap_mask(rows):
    m = np.ones((H, W), bool)
    m[rows] = False
    return m


def test_one_sample_gap_does_not_cut_two_samples_do():
    # Samples every 4 px from row 100: rows 100, 104, ..., 148, 152, ...
    pts = vertical_strands([0.0], 100.0, 496.0, n=100)
    valid = np.ones(1, bool)
    out, _, rep = cut_to_mask(pts, valid, CAM, gap_mask(slice(147, 150)), tolerance_px=0.0)
    assert np.array_equal(out, pts) and rep.cut == 0
    out, _, rep = cut_to_mask(pts, valid, CAM, gap_mask(slice(147, 154)), tolerance_px=0.0)
    assert rep.cut == 1
    assert tip_v(out)[0] == pytest.approx(146.5, abs=0.1)


def test_first_cut_index():
    a = np.ones((5, 8), bool)
    a[1, 3] = False  # single gap: no cut
    a[2, 3:5] = False  # run of two at 3
    a[3, 0:3] = False  # root and samples 1, 2 not allowed: j* = 1 (j >= 1)
    a[4, 7] = False  # lone tip sample: no cut
    np.testing.assert_array_equal(first_cut_index(a), [8, 8, 3, 1, 8])
    np.testing.assert_array_equal(first_cut_index(a, min_run=1), [8, 3, 3, 1, 7])


def test_outside_image_is_allowed():
    # Strands running off the bottom of the image, in a mask covering all of it: never cut.
    pts = vertical_strands([0.0, 20.0], 100.0, 900.0)
    out, _, rep = cut_to_mask(pts, np.ones(2, bool), CAM, np.ones((H, W), bool))
    assert np.array_equal(out, pts) and rep.cut == 0


def test_roots_outside_mask_dropped_and_counted():
    inside = vertical_strands([-20.0, 0.0, 20.0], 200.0, 60.0)  # grow upward inside the mask
    # Root at row 262 (outside the mask dilated by 3 px), then back into the mask.
    hairline = vertical_strands([40.0, 60.0], 262.0, 60.0)
    pts = np.concatenate([inside, hairline])
    valid = np.ones(5, bool)
    out, val, rep = cut_to_mask(pts, valid, CAM, UPPER)
    assert val.all() and np.array_equal(out, pts) and rep.dropped == 0
    out, val, rep = cut_to_mask(pts, valid, CAM, UPPER, remove_outside_roots=True)
    np.testing.assert_array_equal(val, [True, True, True, False, False])
    assert rep.dropped == rep.dropped_root == 2 and rep.dropped_short == 0
    assert np.array_equal(out[:3], pts[:3])
    assert np.array_equal(out[3:], np.broadcast_to(pts[3:, :1], pts[3:].shape))
    assert rep.mean_length_after_mm == pytest.approx(70.0, rel=1e-5)
    # A hidden root is not evidence of visible scalp: kept.
    zbuf = np.full((H, W), -1000.0, np.float32)
    _, val, rep = cut_to_mask(pts, valid, CAM, UPPER, occluder_depth=zbuf,
                              remove_outside_roots=True)
    assert val.all() and rep.dropped_root == 0


def test_strands_cut_to_nothing_are_dropped():
    pts = vertical_strands([0.0, 10.0], 300.0, 450.0)  # entirely below the mask
    pts2 = vertical_strands([20.0], 257.0, 450.0)  # 1.5 px = 0.75 mm inside the dilated mask
    pts = np.concatenate([pts, pts2])
    out, val, rep = cut_to_mask(pts, np.ones(3, bool), CAM, UPPER, min_length_mm=2.0)
    assert not val.any()
    assert rep.cut == 3 and rep.dropped == rep.dropped_short == 3
    assert rep.mean_length_after_mm == 0.0
    assert np.array_equal(out, np.broadcast_to(pts[:, :1], pts.shape))


def test_bad_inputs():
    pts = vertical_strands([0.0], 40.0, 450.0)
    with pytest.raises(CutError, match="mask shape"):
        cut_to_mask(pts, [True], CAM, np.ones((10, 10), bool))
    with pytest.raises(CutError, match="valid"):
        cut_to_mask(pts, [True, True], CAM, UPPER)
    with pytest.raises(CutError, match="points"):
        cut_to_mask(pts[0], [True], CAM, UPPER)
    with pytest.raises(CutError, match="occluder"):
        cut_to_mask(pts, [True], CAM, UPPER, occluder_depth=np.zeros((3, 3)))


def test_signed_distance_edges():
    sd = mask_signed_distance(UPPER)
    np.testing.assert_allclose(sd[250:262, 10], np.arange(250, 262) - 255.5)
    assert np.all(mask_signed_distance(np.zeros((4, 4), bool)) > 1e5)
    assert np.all(mask_signed_distance(np.ones((4, 4), bool)) < -1e5)


# --------------------------------------------------------------------------------------------
# Length variation
# --------------------------------------------------------------------------------------------


def wavy_strands(count=200, n=100, seed=0):
    rng = np.random.default_rng(seed)
    roots = rng.uniform(-80, 80, (count, 3))
    length = rng.uniform(5.0, 200.0, count)
    t = np.linspace(0, 1, n)[None, :] * length[:, None]
    pts = np.repeat(roots[:, None, :], n, axis=1)
    pts[:, :, 0] += 3.0 * np.sin(t / 15.0)
    pts[:, :, 1] -= t
    return pts.astype(np.float32)


def test_vary_lengths_zero_is_identity():
    pts = wavy_strands()
    out = vary_lengths(pts, np.ones(len(pts), bool), seed=7, max_fraction=0.0)
    assert np.array_equal(out, pts)


def test_vary_lengths_bounds_roots_and_samples():
    pts = wavy_strands()
    valid = np.ones(len(pts), bool)
    valid[::10] = False
    before = arc_lengths(pts)[:, -1]
    out = vary_lengths(pts, valid, seed=3, max_fraction=0.3, min_length_mm=10.0)
    after = arc_lengths(out)[:, -1]
    assert out.shape == pts.shape and out.dtype == np.float32
    np.testing.assert_array_equal(out[:, 0], pts[:, 0])
    assert np.array_equal(out[~valid], pts[~valid])
    short = before < 10.0
    assert np.array_equal(out[short], pts[short])  # already below the minimum: untouched
    ok = valid & ~short
    assert np.all(after[ok] >= 10.0 * (1 - 1e-3))
    assert np.all(after[ok] <= before[ok] * (1 + 1e-4))
    assert np.all(after[ok] >= before[ok] * (1 - 0.3) - 0.05)
    assert np.mean(after[ok] < before[ok] - 1e-3) > 0.9
    assert_uniform(out[ok], rtol=0.02)


def test_vary_lengths_straight_exact():
    pts = vertical_strands(np.linspace(-50, 50, 30), 40.0, 450.0)  # 205 mm each
    out = vary_lengths(pts, np.ones(30, bool), seed=1, max_fraction=0.1)
    ratio = arc_lengths(out)[:, -1] / 205.0
    assert np.all((ratio >= 0.9 - 1e-5) & (ratio <= 1.0 + 1e-6))
    assert_uniform(out)
    # Floor: 12 mm strands shortened by up to 90% stop at 10 mm.
    short = vertical_strands([0.0] * 20, 100.0, 124.0)
    out = vary_lengths(short, np.ones(20, bool), seed=2, max_fraction=0.9, min_length_mm=10.0)
    length = arc_lengths(out)[:, -1]
    assert np.all((length >= 10.0 - 1e-4) & (length <= 12.0 + 1e-4))
    assert np.sum(np.abs(length - 10.0) < 1e-4) >= 10


def test_vary_lengths_seeded():
    pts = wavy_strands()
    valid = np.ones(len(pts), bool)
    a = vary_lengths(pts, valid, seed=11)
    b = vary_lengths(pts, valid, seed=11)
    c = vary_lengths(pts, valid, seed=12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_vary_lengths_smoothed_over_neighbours():
    rng = np.random.default_rng(5)
    count = 400
    xs = rng.uniform(-100, 100, count)
    pts = vertical_strands(xs, 40.0, 450.0)  # 205 mm each
    valid = np.ones(count, bool)
    iid = 1 - arc_lengths(vary_lengths(pts, valid, seed=4))[:, -1] / 205.0
    smooth = 1 - arc_lengths(vary_lengths(pts, valid, seed=4, smooth_neighbours=8))[:, -1] / 205.0
    assert np.all((smooth >= -1e-5) & (smooth <= 0.1 + 1e-5))
    assert smooth.std() < 0.6 * iid.std()
    # Neighbouring roots get similar fractions: the smoothed field varies slowly along x.
    order = np.argsort(xs)
    assert np.abs(np.diff(smooth[order])).mean() < 0.5 * np.abs(np.diff(iid[order])).mean()


def test_vary_lengths_bad_fraction():
    with pytest.raises(CutError, match="max_fraction"):
        vary_lengths(wavy_strands(3), np.ones(3, bool), seed=0, max_fraction=1.0)


def test_round_mask_radial_strands_pinhole():
    """Radial strands from the centre of a disc mask (radius 150 px) under a pinhole camera:
    every strand ends on the dilated circle, within the distance transform's accuracy."""
    from hairgraph.hair.camera import PinholeCamera

    K = np.array([[1000.0, 0.0, 256.0], [0.0, 1000.0, 256.0], [0.0, 0.0, 1.0]])
    cam = PinholeCamera(K, R0, [0.0, 0.0, 1000.0], W, H)  # 1 px per mm at depth 1000
    yy, xx = np.mgrid[:H, :W]
    disc = (xx - 256.0) ** 2 + (yy - 256.0) ** 2 <= 150.0**2
    ang = np.linspace(0, 2 * np.pi, 36, endpoint=False)
    t = np.linspace(10.0, 240.0, 100)
    pts = np.zeros((36, 100, 3), np.float32)
    pts[:, :, 0] = np.cos(ang)[:, None] * t
    pts[:, :, 1] = np.sin(ang)[:, None] * t
    out, val, rep = cut_to_mask(pts, np.ones(36, bool), cam, disc, tolerance_px=3.0)
    assert val.all() and rep.cut == 36
    uv = cam.project(out[:, -1])[0]
    r = np.hypot(uv[:, 0] - 256.0, uv[:, 1] - 256.0)
    np.testing.assert_allclose(r, 153.5, atol=0.6)
    assert_uniform(out, rtol=1e-3)


def test_truncation_matches_resample_fixed():
    from hairgraph.hair.cut import _truncate
    from hairgraph.hair.resample import resample_fixed

    pts = wavy_strands(300, seed=3)
    rng = np.random.default_rng(9)
    keep = rng.integers(1, 101, len(pts))
    end = pts[np.arange(len(pts)), keep - 1] + rng.normal(0, 1, (len(pts), 3)).astype(np.float32)
    keep[:3] = 1
    end[:3] = pts[:3, 0]  # zero length: n copies of the root
    tail = np.arange(100)[None, :] >= keep[:, None]
    want = resample_fixed(np.where(tail[..., None], end[:, None], pts), 100)
    got = _truncate(pts, keep, end)
    np.testing.assert_allclose(got, want, atol=1e-4)
    assert np.array_equal(got[:3], np.broadcast_to(pts[:3, :1], (3, 100, 3)))
