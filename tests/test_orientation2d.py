"""2D orientation map (ALGORITHMS.md §6): convention pin, stripes, synthetic hair, sampling."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hairgraph.hair.orientation2d import (
    OrientationMap,
    _bank_pass,
    _SpectralBank,
    double_angle,
    filter_angles,
    gabor_kernel,
    interpolate_double_angle,
    orientation_map,
    orientation_to_rgb,
    sample_directions,
    sample_orientation,
    sample_segment_directions,
)

BIN_DEG = 180.0 / 32


def angle_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """π-periodic absolute angular difference, radians in [0, π/2]."""
    return np.abs(np.mod(a - b + np.pi / 2, np.pi) - np.pi / 2)


def stripes(h: int, w: int, direction: float, period: float = 4.3) -> np.ndarray:
    """Sinusoidal stripes that RUN along (cos d, sin d) in (u, v): constant along that line."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    across = -u * np.sin(direction) + v * np.cos(direction)
    return (0.5 + 0.5 * np.cos(2 * np.pi * across / period)).astype(np.float32)


def inner_mask(h: int, w: int, margin: int = 12) -> np.ndarray:
    m = np.zeros((h, w), bool)
    m[margin:-margin, margin:-margin] = True
    return m


def errors_above_median(om: OrientationMap, truth: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Angular errors in degrees over mask pixels whose confidence exceeds the median."""
    conf = om.confidence[mask]
    err = np.degrees(angle_error(om.theta, truth)[mask])
    return err[conf > np.median(conf)]


# ----------------------------------------------------------------------------------------------
# Convention pin (§0.1): θ from +u toward +v, v down.
# ----------------------------------------------------------------------------------------------


def test_stripes_running_down_right_read_45_degrees():
    img = stripes(96, 96, np.pi / 4)
    mask = inner_mask(96, 96)
    om = orientation_map(img, mask)
    err = errors_above_median(om, np.full(img.shape, np.pi / 4), mask)
    assert err.mean() <= 1.0
    # The mirrored reading (135°, i.e. v pointing up) must be far off.
    theta_deg = np.degrees(np.median(om.theta[mask]))
    assert abs(theta_deg - 45.0) < 1.0


def test_straight_strand_along_plus_u_plus_v_reads_45_degrees():
    canvas = np.zeros((100, 100), np.uint8)
    cv2.line(canvas, (15, 15), (85, 85), 255, 1, cv2.LINE_AA)
    img = cv2.GaussianBlur(canvas.astype(np.float32) / 255, (0, 0), 0.7)
    mask = np.ones(img.shape, bool)
    om = orientation_map(img, mask)
    on_line = np.arange(30, 71)
    theta = om.theta[on_line, on_line]
    assert np.degrees(angle_error(theta, np.pi / 4)).max() <= BIN_DEG
    assert np.all(om.confidence[on_line, on_line] > 0.5)


def test_gabor_kernel_oscillates_along_theta():
    k = gabor_kernel(0.0)  # cosine along +u: the row through the centre oscillates
    assert abs(k.sum()) < 1e-4  # zero DC
    centre = k.shape[0] // 2
    assert k[centre, centre] > 0 and k[centre, centre + 2] < 0  # λ = 4: half period 2 px
    assert k[centre + 2, centre] > 0  # along v (the stripe direction) it stays positive


# ----------------------------------------------------------------------------------------------
# Stripes at several angles
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("degrees", [0.0, 10.0, 45.0, 90.0, 123.0, 170.0])
@pytest.mark.parametrize("period", [3.0, 4.3, 6.0])
def test_stripes_recovered_within_one_bin(degrees, period):
    direction = np.radians(degrees)
    img = stripes(96, 96, direction, period)
    mask = inner_mask(96, 96)
    om = orientation_map(img, mask)
    truth = np.full(img.shape, direction)
    err = errors_above_median(om, truth, mask)
    assert err.mean() <= 5.0  # measured <= 0.8°
    # Within ±1 bin everywhere except a 3 px band along the mask edge, where the refinement
    # passes see the step of the confidence map to 0 outside the mask (§6.4).
    interior = cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    assert errors_above_median(om, truth, interior).max() <= BIN_DEG


@pytest.mark.parametrize("degrees", [0.0, 30.0, 90.0, 135.0])
def test_dog_method_and_abs_single_pass(degrees):
    direction = np.radians(degrees)
    img = stripes(96, 96, direction, 4.3)
    mask = inner_mask(96, 96)
    truth = np.full(img.shape, direction)
    dog = orientation_map(img, mask, method="dog")
    absolute = orientation_map(img, mask, rectify="abs", passes=1)
    assert errors_above_median(dog, truth, mask).mean() <= 5.0
    assert errors_above_median(absolute, truth, mask).mean() <= 5.0


def test_confidence_lower_on_noise_than_on_stripes():
    rng = np.random.default_rng(3)
    img = stripes(128, 128, 0.5)
    img[:, 64:] = rng.random((128, 64), dtype=np.float32)
    om = orientation_map(img)
    on_stripes = om.confidence[16:-16, 8:56].mean()
    on_noise = om.confidence[16:-16, 72:-8].mean()
    assert on_stripes > 0.5
    assert on_noise < 0.5 * on_stripes


def test_output_ranges_and_zero_outside_mask():
    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.random((64, 80), dtype=np.float32), (0, 0), 1.0)
    mask = np.zeros(img.shape, bool)
    mask[10:50, 20:70] = True
    om = orientation_map(img, mask)
    assert om.theta.dtype == np.float32 and om.confidence.dtype == np.float32
    assert om.theta.shape == img.shape
    assert np.all((om.theta >= 0) & (om.theta < np.pi))
    assert np.all((om.confidence >= 0) & (om.confidence <= 1))
    assert np.all(om.confidence[~mask] == 0)
    assert om.confidence[mask].max() > 0.5
    assert np.array_equal(om.mask, mask)


def test_flat_image_has_zero_confidence():
    om = orientation_map(np.full((40, 40), 0.3, np.float32))
    assert np.all(om.confidence == 0)


def test_streaming_confidence_matches_explicit_paris_sum():
    """The closed form of §6.3 equals Σ_k 2 sin²(θ_k − a)(r_k − f)² over an explicit stack."""
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.random((48, 56), dtype=np.float32), (0, 0), 1.2)
    k = 16
    angles = filter_angles(k)
    bank = _SpectralBank(img.shape, pad=8)
    res = _bank_pass(img, bank, lambda i: bank.kernel_spectrum(gabor_kernel(angles[i])), k, "abs")
    border = cv2.BORDER_REFLECT_101
    stack = np.stack(
        [np.abs(cv2.filter2D(img, cv2.CV_32F, gabor_kernel(a), borderType=border)) for a in angles]
    ).astype(np.float64)
    f = stack.max(axis=0)
    a = res.filter_theta.astype(np.float64)
    w2 = (2 * np.sin(angles[:, None, None] - a) ** 2 * (stack - f) ** 2).sum(axis=0)
    np.testing.assert_allclose(res.peak, f, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(res.weight, np.sqrt(w2), rtol=2e-3, atol=2e-3 * np.sqrt(w2).max())
    # The refined angle lies within half a bin of a bin whose response is the maximum.
    chosen = np.round(a / (np.pi / k)).astype(int) % k
    picked = np.take_along_axis(stack, chosen[None], axis=0)[0]
    np.testing.assert_allclose(picked, f, atol=1e-4 * f.max())


def test_invalid_inputs_raise_value_error():
    img = np.zeros((20, 20), np.float32)
    with pytest.raises(ValueError, match="mask shape"):
        orientation_map(img, np.ones((20, 21), bool))
    with pytest.raises(ValueError, match="2D"):
        orientation_map(np.zeros((20, 20, 3), np.float32))
    with pytest.raises(ValueError, match="NaN"):
        orientation_map(np.full((20, 20), np.nan, np.float32))
    with pytest.raises(ValueError, match="method"):
        orientation_map(img, method="sobel")


# ----------------------------------------------------------------------------------------------
# Synthetic hair photo (§10.1 item 3) against its known flow
# ----------------------------------------------------------------------------------------------


def flow_field(u: np.ndarray, v: np.ndarray, size: int) -> np.ndarray:
    """Known smooth hair direction field θ(u, v), radians."""
    return (
        np.pi / 2
        + 0.7 * np.sin(2 * np.pi * u / size * 0.8 + 0.3)
        + 0.5 * np.cos(2 * np.pi * v / size * 0.6)
    )


def synthetic_hair_photo(size: int = 256, strands: int = 1500, steps: int = 60, seed: int = 0):
    """Anti-aliased curves traced along ``flow_field``, shaded, blurred σ 0.7 px, noise 0.02.

    Returns (gray (H, W) float32, true θ (H, W), mask (H, W) bool).
    """
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    mask = (u - size / 2) ** 2 + (v - size / 2) ** 2 < (0.42 * size) ** 2
    inside = np.argwhere(mask)[:, ::-1].astype(np.float64)
    pts = np.zeros((strands, 2 * steps + 1, 2))
    pts[:, steps] = inside[rng.integers(0, len(inside), strands)] + rng.random((strands, 2))
    for sign, idx in ((1, range(steps, 2 * steps)), (-1, range(steps, 0, -1))):
        for i in idx:  # midpoint integration of the flow, all strands at once
            p = pts[:, i]
            t = flow_field(p[:, 0], p[:, 1], size)
            q = p + 0.5 * sign * np.stack([np.cos(t), np.sin(t)], axis=-1)
            t = flow_field(q[:, 0], q[:, 1], size)
            pts[:, i + sign] = p + sign * np.stack([np.cos(t), np.sin(t)], axis=-1)
    # Kajiya–Kay-like shading |sin∠(t, l)|^p with albedo jitter, quantised to 16 grey levels.
    light = rng.random() * np.pi
    tangent = np.arctan2(*(pts[:, -1] - pts[:, 0])[:, ::-1].T)
    shade = np.abs(np.sin(tangent - light)) ** 4 * 0.5 + 0.5
    albedo = rng.uniform(0.5, 1.0, strands)
    levels = np.clip((shade * albedo * 16).astype(int), 0, 15)
    canvas = np.full((size, size), 40, np.uint8)
    for level in range(16):
        curves = [np.round(c * 16).astype(np.int32) for c in pts[levels == level]]
        cv2.polylines(canvas, curves, False, int(70 + 11 * level), 1, cv2.LINE_AA, 4)
    img = cv2.GaussianBlur(canvas.astype(np.float32) / 255, (0, 0), 0.7)
    img += rng.normal(0, 0.02, img.shape).astype(np.float32)
    return np.clip(img, 0, 1), np.mod(flow_field(u, v, size), np.pi), mask


@pytest.mark.parametrize("invert", [False, True], ids=["bright_strands", "dark_strands"])
def test_synthetic_hair_photo_matches_known_flow(invert):
    gray, truth, mask = synthetic_hair_photo()
    if invert:
        gray = 1.0 - gray
    om = orientation_map(gray, mask)
    err = errors_above_median(om, truth, mask)
    assert err.mean() <= 5.0  # issue Done criterion (measured ≈ 1°)
    assert np.degrees(angle_error(om.theta, truth)[mask]).mean() <= 5.0


# ----------------------------------------------------------------------------------------------
# Double-angle field and sampling (§6.5)
# ----------------------------------------------------------------------------------------------


def test_double_angle_identifies_theta_and_theta_plus_pi():
    theta = np.array([[0.3, 1.2]], np.float32)
    conf = np.array([[1.0, 0.5]], np.float32)
    d = double_angle(theta, conf)
    np.testing.assert_allclose(d, double_angle(theta + np.pi, conf), atol=1e-6)
    assert d.shape == (1, 2, 2) and d.dtype == np.float32
    np.testing.assert_allclose(np.hypot(d[..., 0], d[..., 1]), conf, atol=1e-6)


def _random_map(h: int = 40, w: int = 50, seed: int = 0):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, np.pi, (h, w)).astype(np.float32)
    conf = rng.uniform(0.1, 1.0, (h, w)).astype(np.float32)
    return theta, conf


def test_sample_orientation_at_pixel_centres_returns_map_values():
    theta, conf = _random_map()
    dmap = double_angle(theta, conf)
    v, u = np.mgrid[0:40, 0:50]
    uv = np.stack([u.ravel(), v.ravel()], axis=-1).astype(np.float32)
    t, c = sample_orientation(dmap, uv)
    assert t.shape == (2000,) and c.shape == (2000,)
    np.testing.assert_allclose(c, conf.ravel(), atol=1e-5)
    assert np.degrees(angle_error(t, theta.ravel())).max() < 1e-3


def test_sample_orientation_interpolates_double_angle_and_fades_outside():
    theta = np.array([[0.1, np.pi - 0.1]], np.float32)  # 0.1 and -0.1: average 0, not π/2
    dmap = double_angle(theta, np.ones_like(theta))
    t, c = sample_orientation(dmap, np.array([[0.5, 0.0], [-5.0, 0.0], [np.nan, 0.0], [1e9, 1e9]]))
    assert np.degrees(angle_error(t[0], 0.0)) < 0.5
    assert c[0] == pytest.approx(np.cos(0.2), abs=1e-3)
    np.testing.assert_array_equal(c[1:], 0.0)
    with pytest.raises(ValueError, match="uv"):
        sample_orientation(dmap, np.zeros((4, 3)))


def test_sample_orientation_handles_more_than_32767_points():
    theta, conf = _random_map(64, 64, seed=2)
    dmap = double_angle(theta, conf)
    rng = np.random.default_rng(5)
    n = 70_001
    iv = rng.integers(0, 64, (n, 2))
    t, c = sample_orientation(dmap, iv.astype(np.float32))
    assert t.shape == (n,)
    np.testing.assert_allclose(c, conf[iv[:, 1], iv[:, 0]], atol=1e-5)
    assert np.degrees(angle_error(t, theta[iv[:, 1], iv[:, 0]])).max() < 1e-3
    empty_t, empty_c = sample_orientation(dmap, np.zeros((0, 2)))
    assert empty_t.shape == (0,) and empty_c.shape == (0,)


def test_orientation_to_rgb_hue_and_value():
    theta = np.array([[0.0, np.pi / 3, 2 * np.pi / 3, 0.5]], np.float32)
    conf = np.array([[1.0, 1.0, 1.0, 0.0]], np.float32)
    rgb = orientation_to_rgb(theta, conf)
    assert rgb.shape == (1, 4, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[0, 0], [255, 0, 0])  # θ = 0: red
    np.testing.assert_array_equal(rgb[0, 1], [0, 255, 0])  # θ = 60°: green
    np.testing.assert_array_equal(rgb[0, 2], [0, 0, 255])  # θ = 120°: blue
    np.testing.assert_array_equal(rgb[0, 3], [0, 0, 0])  # zero confidence: black


# ----------------------------------------------------------------------------------------------
# The compiled sampler: cv2.remap's interpolation, directions without angles
# ----------------------------------------------------------------------------------------------


def _awkward_points(h: int, w: int, n: int, seed: int) -> np.ndarray:
    """(n, 2) float32 points over and around an h×w image: 1/64-px ties (cv2 rounds 32·u half
    to even), pixel centres, points 0–3 px outside, NaN, ±inf and huge coordinates."""
    rng = np.random.default_rng(seed)
    uv = np.stack([rng.uniform(-3, w + 2, n), rng.uniform(-3, h + 2, n)], axis=-1)
    uv[: n // 8] = np.round(uv[: n // 8] * 64) / 64
    uv[n // 8 : n // 4] = np.round(uv[n // 8 : n // 4])
    uv[-6:] = [[np.nan, 1.0], [1.0, np.nan], [np.inf, 1.0], [1.0, -np.inf], [1e9, 2.0],
               [-1e9, -1e9]]
    return uv.astype(np.float32)


def _map_with_holes(h: int, w: int, seed: int) -> np.ndarray:
    """Random double-angle map with a fifth of its pixels at zero confidence."""
    theta, conf = _random_map(h, w, seed)
    conf[np.random.default_rng(seed + 1).random((h, w)) < 0.2] = 0.0
    return double_angle(theta, conf)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interpolate_double_angle_is_cv2_remap_bit_for_bit(seed):
    dmap = _map_with_holes(37, 53, seed)
    uv = _awkward_points(37, 53, 400 * 50, seed)
    grid_u, grid_v = (np.ascontiguousarray(uv[:, k].reshape(400, 50)) for k in (0, 1))
    ref = cv2.remap(dmap, grid_u, grid_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                    borderValue=0).reshape(-1, 2)
    np.testing.assert_array_equal(interpolate_double_angle(dmap, uv), ref)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sample_directions_agree_with_sample_orientation(seed):
    dmap = _map_with_holes(37, 53, seed)
    uv = _awkward_points(37, 53, 20_000, seed)
    theta, conf = sample_orientation(dmap, uv)
    m, c = sample_directions(dmap, uv)
    assert m.shape == (20_000, 2) and m.dtype == np.float32 and c.dtype == np.float32
    np.testing.assert_allclose(c, conf, rtol=0, atol=1e-6)
    np.testing.assert_allclose(np.hypot(m[:, 0], m[:, 1]), 1.0, atol=1e-6)
    assert (m[:, 1] >= 0).all()  # θ ∈ [0, π)
    line = angle_error(np.arctan2(m[:, 1].astype(np.float64), m[:, 0]), theta.astype(np.float64))
    assert line.max() < 1e-5
    zero = conf == 0  # outside, on zero-confidence pixels, NaN: θ = atan2(±0, ±0)/2
    assert zero.sum() > 1000
    upright = theta[zero] == np.float32(np.pi / 2)  # D = (−0, ±0)
    assert upright.any() and (upright | (theta[zero] == 0)).all()
    np.testing.assert_array_equal(m[zero], np.where(upright[:, None], [0.0, 1.0], [1.0, 0.0]))


@pytest.mark.parametrize("degrees", [0.0, 1e-4, 30.0, 45.0, 89.99, 90.0, 90.01, 135.0, 179.9999])
def test_sample_directions_on_a_constant_map(degrees):
    t = np.radians(degrees)
    dmap = double_angle(np.full((6, 7), t), np.full((6, 7), 0.8))
    uv = np.array([[3.0, 2.0], [0.3, 4.7], [5.99, 0.01], [-0.5, 2.0], [6.5, 5.5], [-1.0, 2.0]])
    m, c = sample_directions(dmap, uv)
    truth = np.array([np.cos(t), np.sin(t)])
    np.testing.assert_allclose(m[:5], [truth] * 5, atol=2e-7)  # same line, and sin θ >= 0
    np.testing.assert_allclose(c, [0.8, 0.8, 0.8, 0.4, 0.2, 0.0], atol=1e-6)  # fades outside
    np.testing.assert_array_equal(m[5], [1.0, 0.0])


def test_sample_directions_of_interpolated_angles_by_hand():
    # D of 0°, 90° and 45° (exact: double_angle's float32 sin 2θ is not): 0° and 90° cancel
    # halfway (0° before, 90° after); 90° and 45° give 67.5°.
    dmap = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]]], np.float32)
    m, c = sample_directions(dmap, [[0.25, 0.0], [0.5, 0.0], [0.75, 0.0], [1.5, 0.0]])
    np.testing.assert_allclose(c, [0.5, 0.0, 0.5, np.sqrt(0.5)], atol=1e-6)
    half = np.radians([0.0, 0.0, 90.0, 67.5])
    np.testing.assert_allclose(m, np.stack([np.cos(half), np.sin(half)], -1), atol=1e-7)


def test_sample_directions_of_an_analytic_angle_field():
    # At pixel centres the sample is the map itself: a swirl's tangent lines, c = 1.
    v, u = np.mgrid[0:48, 0:64].astype(np.float64)
    theta = np.mod(np.arctan2(v - 20.3, u - 30.7) + np.pi / 2, np.pi)
    dmap = double_angle(theta, np.ones_like(theta))
    m, c = sample_directions(dmap, np.stack([u.ravel(), v.ravel()], -1))
    np.testing.assert_allclose(c, 1.0, atol=1e-6)
    truth = np.stack([np.cos(theta.ravel()), np.sin(theta.ravel())], -1)
    np.testing.assert_allclose(m, truth, atol=1e-6)


def test_sample_segment_directions_is_sample_directions_at_the_midpoints():
    dmap = _map_with_holes(37, 53, 4)
    rng = np.random.default_rng(4)
    points = np.cumsum(rng.normal(0, 1.5, (12, 30, 2)), axis=0) + [26.0, 18.0]  # (n, S, 2)
    start, k = 7, 19
    m, conf = np.empty((2, 11, k), np.float32), np.empty((11, k), np.float32)
    sample_segment_directions(dmap, points, m, conf, start)
    span = points[:, start : start + k]
    mid = (span[:-1] + 0.5 * (span[1:] - span[:-1])).astype(np.float32)
    ref_m, ref_c = sample_directions(dmap, mid.reshape(-1, 2))
    np.testing.assert_array_equal(conf.ravel(), ref_c)
    np.testing.assert_array_equal(np.moveaxis(m, 0, -1).reshape(-1, 2), ref_m)
    with pytest.raises(ValueError, match=r"12 \+ K <= 30"):
        sample_segment_directions(dmap, points, m, conf, 12)
    with pytest.raises(ValueError, match="dmap"):
        sample_segment_directions(dmap.astype(np.float64), points, m, conf)
