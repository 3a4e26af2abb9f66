"""Synthetic hair photo renderer: ground truth, visibility, shading, strokes (ALGORITHMS §10.1)."""

import cv2
import numpy as np
import pytest

from hairgraph.hair.camera import (
    PinholeCamera,
    WeakPerspectiveCamera,
    camera_rotation,
    head_depth_buffer,
)
from hairgraph.hair.render_photo import (
    RenderedPhoto,
    linear_to_display,
    render_hair_photo,
    trace_strokes,
)
from hairgraph.hair.tuft import uv_sphere, wavy_hair

SIZE = 128


def frontal_camera(size=SIZE, scale=2.0):
    """Frontal weak-perspective camera: u = s x + c, v = -s y + c, depth = 1000 - z."""
    return WeakPerspectiveCamera(
        camera_rotation(0, 0, 0), [0, 0, 1000], scale, size / 2, size / 2, size, size
    )


def line(start, angle_deg, length, z=0.0, n=30):
    """Frame-H strand (n, 3) whose projection under :func:`frontal_camera` starts at the
    projection of ``start`` (x, y) and runs at the image angle ``angle_deg`` (from +u toward
    +v, so 45 runs toward +u+v, i.e. right and down on screen)."""
    a = np.radians(angle_deg)
    d = np.array([np.cos(a), -np.sin(a), 0.0])  # +u = +x, +v = -y
    p0 = np.array([start[0], start[1], z])
    return p0[None] + np.linspace(0.0, length, n)[:, None] * d[None]


def distance_to_polyline(q, poly):
    """Distance (m,) from points q (m, 2) to the polyline poly (k, 2)."""
    a, b = poly[:-1][None], poly[1:][None]
    ab = b - a
    t = np.clip(np.sum((q[:, None] - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0, 1)
    closest = a + t[..., None] * ab
    return np.min(np.linalg.norm(q[:, None] - closest, axis=-1), axis=1)


def angular_error(a, b):
    d = np.abs(np.mod(a - b, np.pi))
    return np.minimum(d, np.pi - d)


# (u0, v0, angle in degrees, length in px) on the 128 px frontal photo: well separated.
LINES = [
    (8, 8, 0.0, 80),
    (8, 24, 30.0, 80),
    (8, 60, 45.0, 44),
    (100, 14, 90.0, 36),
    (126, 40, 135.0, 40),
    (48, 112, 160.0, 30),
]
LINE_ANGLES = [a for _, _, a, _ in LINES]


def image_line(u0, v0, angle_deg, length_px, scale=2.0, size=SIZE):
    """Frame-H strand whose :func:`frontal_camera` projection starts at (u0, v0) px."""
    start = ((u0 - size / 2) / scale, (size / 2 - v0) / scale)
    return line(start, angle_deg, length_px / scale)


@pytest.fixture(scope="module")
def lines_photo():
    """Straight strands at known image angles plus a half-circle arc (centre (80, 88) px,
    radius 24 px, from angle 0 through the bottom)."""
    strands = [image_line(*spec) for spec in LINES]
    th = np.linspace(0, np.pi, 30)
    arc = np.stack([8 + 12 * np.cos(th), -12 - 12 * np.sin(th), np.zeros_like(th)], -1)
    pts = np.stack(strands + [arc]).astype(np.float32)
    cam = frontal_camera()
    return cam, pts, render_hair_photo(cam, pts, seed=3)


# --------------------------------------------------------------------------------------------
# Ground-truth maps
# --------------------------------------------------------------------------------------------


def test_output_types_and_ranges(lines_photo):
    cam, pts, r = lines_photo
    assert isinstance(r, RenderedPhoto)
    assert r.image.shape == (SIZE, SIZE, 3) and r.image.dtype == np.float32
    assert r.image.min() >= 0.0 and r.image.max() <= 1.0
    assert r.mask.dtype == bool and r.strand_id.dtype == np.int32
    assert r.theta.dtype == np.float32 and r.direction.shape == (SIZE, SIZE, 2)
    m = r.mask
    assert np.all((r.theta[m] >= 0) & (r.theta[m] < np.pi))
    assert np.all(r.theta[~m] == 0) and np.all(r.direction[~m] == 0)
    assert np.all(np.isinf(r.depth[~m])) and np.all(np.isfinite(r.depth[m]))
    assert np.all(r.strand_id[~m] == -1) and np.all(r.strand_id[m] >= 0)
    assert np.allclose(np.linalg.norm(r.direction[m], axis=-1), 1.0, atol=1e-4)
    # Depth under this camera is 1000 - z = 1000 mm for strands in the z = 0 plane.
    assert np.allclose(r.depth[m], 1000.0, atol=1e-3)
    assert np.all(np.isinf(r.head_depth))


def test_mask_matches_polyline_rasterisation(lines_photo):
    cam, pts, r = lines_photo
    uv, _ = cam.project(pts)
    ref = np.zeros((SIZE, SIZE), np.uint8)
    polys = [np.round(p * 16).astype(np.int32) for p in uv]
    cv2.polylines(ref, polys, False, 1, 1, cv2.LINE_8, 4)
    ref = ref.astype(bool)
    # Two valid 1 px rasterisations of a curve differ in the corner pixel they pick at each
    # staircase step, so compare with 1 px tolerance: IoU of the 3x3-dilated masks, and every
    # pixel of each within 1 px of the other.
    k = np.ones((3, 3), np.uint8)
    dm = cv2.dilate(r.mask.astype(np.uint8), k).astype(bool)
    dr = cv2.dilate(ref.astype(np.uint8), k).astype(bool)
    assert (dm & dr).sum() / (dm | dr).sum() >= 0.9
    assert np.all(dr[r.mask]) and np.all(dm[ref])
    # Exact-pixel agreement is still high, and the mask is about 1 px wide.
    assert (r.mask & ref).sum() / (r.mask | ref).sum() >= 0.75
    assert 0.9 <= r.mask.sum() / ref.sum() <= 1.25


def test_theta_and_direction_follow_each_line(lines_photo):
    cam, pts, r = lines_photo
    for i, angle in enumerate(LINE_ANGLES):
        px = r.strand_id == i
        assert px.sum() >= 15, f"strand {i} missing"
        err = np.degrees(angular_error(r.theta[px], np.radians(angle)))
        assert err.max() < 0.5, (i, angle, err.max())
        want = np.array([np.cos(np.radians(angle)), np.sin(np.radians(angle))])
        assert np.all(r.direction[px] @ want > 0.999), f"strand {i} is not root -> tip"
    # Angle convention: 45 degrees runs toward +u+v.
    d45 = r.direction[r.strand_id == LINE_ANGLES.index(45.0)]
    assert np.all(d45[:, 0] > 0.7) and np.all(d45[:, 1] > 0.7)


def test_theta_on_circle_arc(lines_photo):
    cam, pts, r = lines_photo
    arc = len(LINE_ANGLES)
    px = np.argwhere(r.strand_id == arc)
    assert len(px) > 40
    # Arc centre at frame-H (8, -12) -> image (64 + 16, 64 + 24); the tangent of a circle is
    # perpendicular to the radius.
    centre = np.array([64 + 16.0, 64 + 24.0])
    radial = np.arctan2(px[:, 0] - centre[1], px[:, 1] - centre[0])
    want = np.mod(radial + np.pi / 2, np.pi)
    err = np.degrees(angular_error(r.theta[px[:, 0], px[:, 1]], want))
    assert np.median(err) < 3.0 and err.max() < 10.0
    # Directed: the arc starts at angle 0 (x = +20 mm) and runs through the bottom (v grows),
    # so on screen it turns clockwise in (u, v): direction = (-sin, cos) of the radial angle.
    d = r.direction[px[:, 0], px[:, 1]]
    expect = np.stack([-np.sin(radial), np.cos(radial)], -1)
    assert np.mean(np.sum(d * expect, -1) > 0.9) > 0.95


def test_nearer_of_two_crossing_strands_wins():
    cam = frontal_camera()
    horizontal = line((-20, 0), 0.0, 40, z=10.0)  # nearer: depth 990
    vertical = line((0, 20), 90.0, 40, z=-10.0)  # farther: depth 1010
    for order in ((horizontal, vertical), (vertical, horizontal)):
        pts = np.stack(order).astype(np.float32)
        r = render_hair_photo(cam, pts, seed=0)
        near = 0 if order[0] is horizontal else 1
        assert r.strand_id[64, 64] == near
        assert r.depth[64, 64] == pytest.approx(990.0, abs=1e-3)
        assert r.theta[64, 64] == pytest.approx(0.0, abs=1e-3)
        # Away from the crossing, the farther strand is still the nearest surface.
        assert np.all(r.strand_id[50:60, 64] == 1 - near)
        assert r.depth[55, 64] == pytest.approx(1010.0, abs=1e-3)


def test_head_hides_hair_behind_it_and_not_in_front():
    cam = frontal_camera()
    verts, faces = uv_sphere(radius=15.0, n_lat=16, n_lon=32)  # covers u, v in 34..94
    behind = line((-10, 8), 0.0, 20, z=-50.0)
    front = line((-10, -8), 0.0, 20, z=50.0)
    beside = line((-28, 25), 0.0, 10, z=-50.0)  # behind the head plane but not behind it
    pts = np.stack([behind, front, beside]).astype(np.float32)
    r = render_hair_photo(cam, pts, None, verts, faces, seed=0)
    assert not np.any(r.strand_id == 0)
    assert np.sum(r.strand_id == 1) >= 38 and np.sum(r.strand_id == 2) >= 18
    zb = head_depth_buffer(cam, verts, faces)
    assert np.array_equal(np.isfinite(r.head_depth), np.isfinite(zb))
    # The head shows where the hidden strand would be: skin colour, not background.
    assert np.abs(r.image[64 - 16, 64] - r.image[5, 5]).max() > 0.05
    # Hair on the head surface, or just under the faceted mesh (< head_eps_mm), is drawn;
    # hair 2 mm inside the head is not.
    a = np.linspace(-0.6, 0.6, 20)
    for radius, drawn in ((15.0, True), (14.5, True), (13.0, False)):
        arc = np.stack([radius * np.sin(a), np.zeros_like(a), radius * np.cos(a)], -1)
        r2 = render_hair_photo(cam, arc[None].astype(np.float32), None, verts, faces)
        assert (np.sum(r2.strand_id == 0) >= 25) == drawn, radius


def test_invalid_strands_are_not_drawn(lines_photo):
    cam, pts, _ = lines_photo
    valid = np.ones(len(pts), bool)
    valid[1] = False
    r = render_hair_photo(cam, pts, valid, seed=3)
    assert not np.any(r.strand_id == 1) and np.any(r.strand_id == 0)


def test_pinhole_camera_projects_like_camera_project():
    k = [[400.0, 0.0, 64.0], [0.0, 400.0, 64.0], [0.0, 0.0, 1.0]]
    cam = PinholeCamera(k, camera_rotation(10, 5, 0), [0, 0, 600], SIZE, SIZE)
    pts = np.stack([line((-40, 30), 20.0, 70, z=20.0), line((-30, -20), 70.0, 50)])
    r = render_hair_photo(cam, pts.astype(np.float32), seed=0)
    uv, depth = cam.project(pts)
    for i in range(2):
        ys, xs = np.nonzero(r.strand_id == i)
        d = distance_to_polyline(np.stack([xs, ys], -1).astype(float), uv[i])
        assert len(xs) > 20 and d.max() <= 0.75
        # Depth of a pixel agrees with the depth of the nearest strand point.
        j = np.argmin(np.linalg.norm(uv[i][None] - np.stack([xs, ys], -1)[:, None], axis=-1), 1)
        assert np.all(np.abs(r.depth[ys, xs] - depth[i][j]) < 2.0)


def test_shading_gives_strand_scale_contrast_and_highlights():
    cam = WeakPerspectiveCamera(camera_rotation(180, 0, 0), [0, 0, 1000], 0.6, 64, 40, 128, 128)
    pts = wavy_hair(600, seed=1)
    verts, faces = uv_sphere()
    r = render_hair_photo(cam, pts, None, verts, faces, seed=2, noise_sigma=0.0)
    luma = r.image @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    inner = cv2.erode(r.mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    # Neighbouring pixels across the hair differ (strand texture, not a flat fill).
    high = luma - cv2.GaussianBlur(luma, (0, 0), 3.0)
    assert np.std(high[inner]) > 0.01
    # A highlight: the brightest hair is much brighter than the typical hair.
    assert np.percentile(luma[inner], 99) > 1.8 * np.median(luma[inner])


def test_deterministic_from_seed(lines_photo):
    cam, pts, r = lines_photo
    again = render_hair_photo(cam, pts, seed=3)
    assert np.array_equal(r.image, again.image) and np.array_equal(r.theta, again.theta)
    other = render_hair_photo(cam, pts, seed=4)
    assert not np.array_equal(r.image, other.image)
    assert np.array_equal(r.mask, other.mask)  # the geometry does not depend on the seed


def test_supersample_one_and_width_change_footprint_only(lines_photo):
    cam, pts, r = lines_photo
    r1 = render_hair_photo(cam, pts, seed=3, supersample=1, strand_width_px=3.0)
    # The ground truth is the same point-splat z-buffer (up to which of two equally deep
    # samples of a strand wins a pixel).
    assert np.array_equal(r1.mask, r.mask)
    assert np.degrees(angular_error(r1.theta, r.theta)).max() < 3.0
    dark = r.image.sum(-1) < r.image[2, 2].sum() - 0.1  # hair is darker than the background
    dark1 = r1.image.sum(-1) < r1.image[2, 2].sum() - 0.1
    assert dark1.sum() > 1.5 * dark.sum()


def test_bad_inputs_raise():
    cam = frontal_camera()
    with pytest.raises(ValueError):
        render_hair_photo(cam, np.zeros((3, 1, 3), np.float32))
    with pytest.raises(ValueError):
        render_hair_photo(cam, np.zeros((3, 5, 3), np.float32), valid=np.ones(2, bool))
    with pytest.raises(ValueError):
        render_hair_photo(cam, np.zeros((3, 5, 3), np.float32), supersample=0)


def test_linear_to_display_is_srgb():
    x = np.array([0.0, 0.002, 0.0031308, 0.18, 0.5, 1.0, 1.5, -0.2])
    out = linear_to_display(x)
    assert out.dtype == np.uint8
    assert out.tolist() == [0, 7, 10, 118, 188, 255, 255, 0]


# --------------------------------------------------------------------------------------------
# Synthetic strokes
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stroke_scene():
    """Long separated strands on a 256 px frontal photo (u = 2x + 128, v = 128 - 2y): strand 3
    passes behind a small sphere head, strand 1 goes under a band of nearer strands."""
    cam = frontal_camera(size=256, scale=2.0)
    verts, faces = uv_sphere(radius=15.0, n_lat=16, n_lon=32, centre=(20.0, 30.0, 0.0))
    strands = [
        line((-55, 50), -10.0, 50),  # 0: free
        line((-50, -5), 10.0, 90),  # 1: under the covering band from u = 128 on
        line((-10, -55), -60.0, 50),  # 2: free
        line((-25, 30), 0.0, 80, z=-40.0),  # 3: behind the head from u = 138 on
        line((-40, -60), -30.0, 40),  # 4: free
    ]
    covering = [line((x, -5), 90.0, 20, z=10.0) for x in np.arange(0.0, 5.01, 0.5)]
    pts = np.stack(strands + covering).astype(np.float32)
    r = render_hair_photo(cam, pts, None, verts, faces, seed=0)
    return cam, pts, r


def test_strokes_follow_visible_strands_root_to_tip(stroke_scene):
    cam, pts, r = stroke_scene
    strokes, ids = trace_strokes(
        r, cam, pts, count=4, min_length_px=70, seed=1, noise_px=0.0, return_strand_ids=True
    )
    assert len(strokes) == 4 and sorted(ids.tolist()) == [0, 1, 2, 4]
    uv, _ = cam.project(pts)
    for s, i in zip(strokes, ids, strict=True):
        assert s.dtype == np.float32 and s.ndim == 2 and s.shape[1] == 2
        assert np.linalg.norm(s[0] - uv[i, 0]) < 1.0  # starts at the projected root
        assert distance_to_polyline(s.astype(float), uv[i]).max() < 1.0
        along = np.linalg.norm(s - uv[i, 0], axis=1)
        assert np.all(np.diff(along) > 0)  # root -> tip on these straight strands
        gaps = np.linalg.norm(np.diff(s, axis=0), axis=1)
        assert np.allclose(gaps, gaps.mean(), rtol=1e-3) and abs(gaps.mean() - 5.0) < 0.5
        assert along[-1] >= 0.8 * 70 - 1


def test_strokes_stop_where_the_strand_goes_behind_head_or_hair(stroke_scene):
    cam, pts, r = stroke_scene
    strokes, ids = trace_strokes(
        r, cam, pts, count=20, min_length_px=30, seed=0, noise_px=0.0, tip_trim=(0.0, 0.0),
        return_strand_ids=True,
    )
    ids = ids.tolist()
    assert 1 in ids and 3 in ids
    behind_head = strokes[ids.index(3)]
    head_cols = np.flatnonzero(np.isfinite(r.head_depth[68]))
    assert head_cols[0] == pytest.approx(138, abs=1)
    assert abs(behind_head[-1, 0] - head_cols[0]) <= 3.0
    under_hair = strokes[ids.index(1)]
    assert abs(under_hair[-1, 0] - 128.0) <= 3.0
    # The covering strands are themselves fully visible (40 px) and traced whole.
    for s, i in zip(strokes, ids, strict=True):
        if i >= 5:
            assert np.sum(np.linalg.norm(np.diff(s, axis=0), axis=1)) == pytest.approx(40, abs=1)


def test_stroke_noise_is_smooth_and_bounded(stroke_scene):
    cam, pts, r = stroke_scene
    strokes, ids = trace_strokes(
        r, cam, pts, count=4, min_length_px=70, seed=5, noise_px=3.0, correlation_px=30.0,
        return_strand_ids=True,
    )
    uv, _ = cam.project(pts)
    offsets = []
    for s, i in zip(strokes, ids, strict=True):
        d = distance_to_polyline(s.astype(float), uv[i])
        assert d.max() < 4 * 3.0 and np.linalg.norm(s[0] - uv[i, 0]) < 4 * 3.0
        offsets.append(d)
        # Smooth: successive 5 px steps turn little.
        step = np.diff(s, axis=0)
        a, b = step[:-1], step[1:]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        turn = np.abs(np.arctan2(cross, np.sum(a * b, 1)))
        assert np.degrees(turn).max() < 15.0
    assert np.mean(np.concatenate(offsets)) > 0.3  # the noise is really there


def test_strokes_deterministic(stroke_scene):
    cam, pts, r = stroke_scene
    a = trace_strokes(r, cam, pts, count=3, min_length_px=70, seed=7)
    b = trace_strokes(r, cam, pts, count=3, min_length_px=70, seed=7)
    assert len(a) == 3 and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    c = trace_strokes(r, cam, pts, count=3, min_length_px=70, seed=8)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_short_hair_relaxes_the_stroke_length():
    """Strands 25 mm long (50 px) and min_length 80 px: none qualifies at the strict level,
    so the tracer halves the length (40 px) and traces them whole, root to tip."""
    cam = frontal_camera(size=256, scale=2.0)
    pts = np.stack([line((x, 40.0), 90.0, 25.0) for x in (-45.0, -15.0, 15.0, 45.0)])
    r = render_hair_photo(cam, pts.astype(np.float32), None, None, None, seed=0)
    strokes, ids = trace_strokes(r, cam, pts, count=3, min_length_px=80, seed=0, noise_px=0.0,
                                 tip_trim=(0.0, 0.0), return_strand_ids=True)
    assert len(strokes) == 3
    uv, _ = cam.project(pts)
    for s, i in zip(strokes, ids, strict=True):
        assert np.linalg.norm(s[0] - uv[i, 0]) < 1.0 and np.linalg.norm(s[-1] - uv[i, -1]) < 1.5
    # A floor: nothing shorter than MIN_RELAXED_LENGTH_PX is ever traced.
    tiny = np.stack([line((x, 40.0), 90.0, 5.0) for x in (-45.0, 0.0, 45.0)])
    r = render_hair_photo(cam, tiny.astype(np.float32), None, None, None, seed=0)
    assert trace_strokes(r, cam, tiny, count=3, min_length_px=80, seed=0) == []


def test_relaxation_ladder_is_strict_first_then_loosens():
    from hairgraph.hair.render_photo import MIN_RELAXED_LENGTH_PX, _relaxation_ladder

    levels = list(_relaxation_ladder(2.0, 4.0, 80.0))
    assert levels[0] == (2.0, 4.0, 80.0)
    eps, gaps, lengths = zip(*levels, strict=True)
    assert all(e > 2.0 for e in eps[1:]) and all(g > 4.0 for g in gaps[1:])
    assert list(lengths) == sorted(lengths, reverse=True) and lengths[-1] == 20.0
    assert min(x for *_, x in _relaxation_ladder(2.0, 4.0, 30.0)) == MIN_RELAXED_LENGTH_PX
    assert min(x for *_, x in _relaxation_ladder(2.0, 4.0, 10.0)) == 10.0  # never above it


def test_strokes_from_a_dense_hairstyle():
    # Side view: the hairline roots are visible, the hair combed back from them.
    cam = WeakPerspectiveCamera(camera_rotation(90, -5, 0), [0, 0, 1000], 0.8, 128, 90, 256, 256)
    verts, faces = uv_sphere()
    pts = wavy_hair(1500, seed=4)
    r = render_hair_photo(cam, pts, None, verts, faces, seed=0)
    strokes, ids = trace_strokes(
        r, cam, pts, count=5, seed=0, noise_px=0.0, tip_trim=(0.0, 0.0), return_strand_ids=True
    )
    assert len(strokes) == 5
    uv, z = cam.project(pts)
    front = np.minimum(r.depth, r.head_depth)
    for s, i in zip(strokes, ids, strict=True):
        assert np.linalg.norm(s[0] - uv[i, 0]) < 1.0
        assert np.sum(np.linalg.norm(np.diff(s, axis=0), axis=1)) >= 80 - 1
        # Every stroke point lies on its strand where the strand is (nearly) the visible
        # surface: the depth of the nearest strand vertex vs the photo's nearest surface.
        j = np.argmin(np.linalg.norm(uv[i][None] - s[:, None], axis=-1), axis=1)
        iu, iv = np.rint(s[:, 0]).astype(int), np.rint(s[:, 1]).astype(int)
        hidden = z[i, j] > front[iv, iu] + 2.0 + 1.5  # + slack for the vertex spacing
        assert hidden.mean() < 0.1


# --------------------------------------------------------------------------------------------
# End to end with the orientation filter (issue Done criterion: photo vs ground truth <= 5°)
# --------------------------------------------------------------------------------------------


def test_orientation_map_recovers_ground_truth_within_5_degrees():
    from hairgraph.hair.orientation2d import orientation_map

    size = 256
    cam = WeakPerspectiveCamera(
        camera_rotation(180, -5, 0), [0, 0, 1000], size / 420, size / 2, 0.4 * size, size, size
    )
    verts, faces = uv_sphere()
    pts = wavy_hair(2000, seed=0, wave=5.0, period=80.0)  # ~3 px amplitude, ~49 px period
    r = render_hair_photo(cam, pts, None, verts, faces, seed=0)
    display = linear_to_display(r.image).astype(np.float32) / 255.0
    luma = display @ np.array([0.299, 0.587, 0.114], np.float32)
    om = orientation_map(luma, r.mask)
    assert r.mask.mean() > 0.3
    # The ground truth really is wavy: its orientation spreads over tens of degrees.
    assert np.degrees(np.std(r.theta[r.mask])) > 10.0
    confident = r.mask & (om.confidence > np.median(om.confidence[r.mask]))
    err = np.degrees(angular_error(om.theta[confident], r.theta[confident]))
    assert err.mean() <= 5.0, err.mean()
