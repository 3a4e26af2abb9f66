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
    orientation_map,
    orientation_to_rgb,
    sample_orientation,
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
