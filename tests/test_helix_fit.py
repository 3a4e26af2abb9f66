"""Known answers for the piecewise-helix depth of ALGORITHMS §8 (hairgraph.hair.helix_fit).

Synthetic helices are built with the closed form itself, seen orthographically (camera
axes: x right, y down, z depth) at 2.5 px/mm, and fitted from their 2D projection with an
uninformative (flat) or a course-only depth prior. What the projection determines -- radius,
pitch, the depth profile up to the mirror image z -> -z (which also flips handedness) --
is checked; with a course prior the mirror, and so the handedness, is fixed too.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hairgraph.hair import helix_kernels
from hairgraph.hair.camera import PinholeCamera, WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.helix import (
    helix_curvature,
    helix_element,
    helix_element_shape,
    helix_torsion,
)
from hairgraph.hair.helix_fit import (
    HelixFitParams,
    _block_tridiagonal_step,
    build_dictionary,
    fit_helices,
    fit_orthographic,
    on_prior_course,
    reprojection_error,
)
from hairgraph.hair.resample import resample_fixed

SCALE = 2.5  # px per mm


def _rot(vec) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(vec, dtype=np.float64)).as_matrix()


def _element_strand(pieces, frame, n: int = 100) -> np.ndarray:
    """A G1 chain of helix elements ``[(length, curvature, torsion), ...]`` from the start
    frame ``frame`` (columns N, B, T) at the origin, resampled to n points (n, 3)."""
    out, p0, f = [], np.zeros(3), np.asarray(frame, dtype=np.float64)
    for length, k, t in pieces:
        s = np.linspace(0.0, length, 2000)
        loc, _ = helix_element(s, k, t)
        out.append(p0 + loc @ f.T)
        p0 = out[-1][-1]
        f = f @ _rot([0.0, k * length, t * length])  # the frame turns about (0, k, t)
    return resample_fixed(np.concatenate(out)[None], n)[0].astype(np.float64)


def _helix(radius, pitch, hand, tilt_deg, length, n=100, spin=0.0, phase=0.0) -> np.ndarray:
    """A helix (n, 3) with its axis ``tilt_deg`` from the view direction (+z; 90 = in the
    image plane), turned by ``spin`` in the image and ``phase`` about its axis."""
    k, t = helix_curvature(radius, pitch), helix_torsion(radius, pitch, hand)
    axis_local = np.array([0.0, k, t]) / np.hypot(k, t) * hand  # the direction it advances
    target = _rot([0, 0, spin]) @ _rot([np.radians(tilt_deg), 0, 0]) @ np.array([0, 0, 1.0])
    align, _ = Rotation.align_vectors([target], [axis_local])
    frame = _rot(target * phase) @ align.as_matrix()
    return _element_strand([(length, k, t)], frame, n)


def _fit(strands, prior=None, params=None):
    """fit_orthographic of (S, n, 3) camera-plane strands at SCALE; prior defaults to flat."""
    z = strands[..., 2] - strands[:, :1, 2]
    prior = np.zeros_like(z) if prior is None else prior
    return fit_orthographic(strands[..., :2], prior, SCALE, params)


def _depth_error(fit_depth, truth, mirror_free=True):
    """RMS depth error (S,) relative to the root, up to the global mirror if asked."""
    zt = truth[..., 2] - truth[:, :1, 2]
    e = np.sqrt(np.mean((fit_depth - zt) ** 2, axis=1))
    if mirror_free:
        e = np.minimum(e, np.sqrt(np.mean((-fit_depth - zt) ** 2, axis=1)))
    return e


def _mirror_sign(fit_depth, truth):
    zt = truth[..., 2] - truth[:, :1, 2]
    return np.where(np.mean((fit_depth - zt) ** 2, axis=1) <= np.mean((fit_depth + zt) ** 2,
                                                                        axis=1), 1, -1)


def _course(x):
    """The depth of a strand's straight course (its principal line), relative to the root."""
    c = x.mean(axis=0)
    d = np.linalg.svd(x - c)[2][0]
    line = c + ((x - c) @ d)[:, None] * d
    return line[:, 2] - line[0, 2]


# ----------------------------------------------------------------------------------------------
# The closed form and the kernels
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("hand", [1, -1])
def test_helix_element_has_the_curvature_and_torsion_it_was_given(hand):
    r, pitch = 4.0, 15.0
    k, t = helix_curvature(r, pitch), helix_torsion(r, pitch, hand)
    s = np.linspace(0.0, 80.0, 4001)
    p, tan = helix_element(s, k, t)
    np.testing.assert_allclose(np.linalg.norm(tan, axis=1), 1.0, atol=1e-12)
    d1 = np.gradient(p, s, axis=0)
    np.testing.assert_allclose(d1[5:-5], tan[5:-5], atol=1e-5)
    d2 = np.gradient(d1, s, axis=0)
    d3 = np.gradient(d2, s, axis=0)
    cr = np.cross(d1, d2)
    mid = slice(20, -20)
    np.testing.assert_allclose(np.linalg.norm(cr, axis=1)[mid], k, rtol=1e-4)
    tau = np.einsum("ki,ki->k", cr, d3) / np.einsum("ki,ki->k", cr, cr)
    np.testing.assert_allclose(tau[mid], t, rtol=1e-3)
    radius, pitch_back, handed = helix_element_shape(k, t)
    assert radius == pytest.approx(r) and pitch_back == pytest.approx(pitch)
    assert handed == hand


def test_helix_element_limits_are_a_line_and_a_circle():
    s = np.array([0.0, 1.0, 2.0])
    line, _ = helix_element(s, 0.0, 0.3)
    np.testing.assert_allclose(line, [[0, 0, 0], [0, 0, 1], [0, 0, 2]], atol=1e-15)
    circle, _ = helix_element(np.array([np.pi]), 1.0, 0.0)  # half a unit circle
    np.testing.assert_allclose(circle[0], [2.0, 0.0, 0.0], atol=1e-12)
    tiny, _ = helix_element(np.array([1.0]), 1e-9, 1e-9)  # the series branch
    np.testing.assert_allclose(tiny[0], [0.5e-9, 0.0, 1.0], atol=1e-15)


def test_kernel_jacobian_matches_central_differences():
    rng = np.random.default_rng(1)
    b, m = 40, 32
    x = np.zeros((b, 9))
    x[:, 6], x[:, 7] = rng.uniform(0, 6, b), rng.uniform(-3, 3, b)
    x[:, 8], x[:, :3] = rng.uniform(-1, 1, b), rng.normal(0, 0.3, (b, 3))
    base = Rotation.random(b, random_state=1).as_matrix()
    ell, origin = rng.uniform(1, 5, b), rng.normal(0, 1, (b, 3))
    dense, spx = np.full(b, 64), np.full(b, 2.5)
    q = np.concatenate([rng.normal(0, 1, (b, m, 3)), rng.normal(0, 0.2, (b, m, 2))], axis=2)
    rows = 3 * m + 12
    terms, jac = np.empty((b, rows)), np.empty((b, rows, 9))
    helix_kernels.piece_terms(x, base, ell, origin, dense, q, spx, True, terms, jac, 0, b)
    h, dummy = 1e-6, np.empty((1, 1, 1))
    for col in range(9):
        tp, tm = np.empty((b, rows)), np.empty((b, rows))
        for sign, out in ((1, tp), (-1, tm)):
            xs = x.copy()
            xs[:, col] += sign * h
            helix_kernels.piece_terms(xs, base, ell, origin, dense, q, spx, False, out, dummy,
                                      0, b)
        fd = (tp - tm) / (2 * h)
        assert np.abs(fd - jac[:, :, col]).max() <= 1e-4 * max(np.abs(fd).max(), 1.0)


def test_block_tridiagonal_step_matches_the_dense_solve():
    rng = np.random.default_rng(0)
    s, k = 3, 4
    j = rng.normal(size=(s, 50, 9 * k))
    a = np.einsum("sri,srj->sij", j, j)
    band = np.kron(np.abs(np.subtract.outer(np.arange(k), np.arange(k))) <= 1, np.ones((9, 9)))
    a *= band
    g = rng.normal(size=(s, 9 * k))
    lam = np.array([1e-3, 0.1, 1.0])
    diag = np.stack([a[:, 9 * i : 9 * i + 9, 9 * i : 9 * i + 9] for i in range(k)], axis=1)
    upper = np.stack([a[:, 9 * i : 9 * i + 9, 9 * i + 9 : 9 * i + 18] for i in range(k - 1)], 1)
    step = _block_tridiagonal_step(diag, upper, g.reshape(s, k, 9), lam).reshape(s, -1)
    d = np.einsum("sii->si", a)
    dense = a.copy()
    idx = np.arange(9 * k)
    dense[:, idx, idx] += lam[:, None] * d + 1e-12 * d.max(axis=1)[:, None]
    np.testing.assert_allclose(step, -np.linalg.solve(dense, g[..., None])[..., 0], atol=1e-10)


def test_dictionary_shapes_are_normalised_and_cover_both_handednesses():
    d = build_dictionary()
    shapes = d.shapes.reshape(len(d.shapes), -1, 2)
    np.testing.assert_allclose(shapes[:, 0], 0.0, atol=1e-6)  # start at the origin
    np.testing.assert_allclose(shapes[:, -1, 0], 1.0, atol=1e-5)  # the chord on +x, 1 long
    np.testing.assert_allclose(shapes[:, -1, 1], 0.0, atol=1e-5)
    assert set(np.unique(d.handedness)) == {-1, 1}
    assert 12_000 < len(d.shapes) <= 2 * 11 * 7 * 6 * 18
    assert d.classes[0] == 0 and d.classes[-1] == len(d.shapes)
    tilt = np.degrees(np.abs(d.tilt))
    assert tilt[: d.classes[1]].max() < 35 and tilt[d.classes[2] :].min() >= 65
    assert build_dictionary() is build_dictionary(32)  # built once per process


# ----------------------------------------------------------------------------------------------
# Single helices
# ----------------------------------------------------------------------------------------------

CASES = [  # radius mm, pitch mm, handedness, axis tilt from the view direction, deg
    (5.0, 20.0, 1, 90.0),
    (5.0, 20.0, -1, 80.0),
    (8.0, 30.0, 1, 60.0),
    (4.0, 12.0, -1, 50.0),
    (6.0, 40.0, 1, 75.0),
    (10.0, 35.0, -1, 85.0),
]


def test_a_helix_gives_back_its_radius_pitch_and_depth():
    strands = np.array([_helix(r, p, h, tilt, 200.0, spin=0.7 * i, phase=1.3 * i)
                        for i, (r, p, h, tilt) in enumerate(CASES)])
    fit = _fit(strands)  # flat prior: depth only up to the mirror image
    err = _depth_error(fit.depth, strands)
    sign = _mirror_sign(fit.depth, strands)
    pc = fit.pieces
    for i, (r, p, h, _) in enumerate(CASES):
        sl = slice(pc.offsets[i], pc.offsets[i + 1])
        assert 1 <= sl.stop - sl.start <= 4
        np.testing.assert_allclose(pc.radius[sl], r, rtol=0.05)
        np.testing.assert_allclose(pc.pitch[sl], p, rtol=0.05)
        # The mirror image of a helix is a helix of the other hand with the same projection.
        assert np.all(pc.handedness[sl] * sign[i] == h)
        assert not pc.fallback[sl].any()
        assert err[i] <= 0.1 * r, (i, err[i])
    assert np.all(fit.rms_px < 0.5)


def test_a_course_prior_fixes_the_mirror_image_and_the_handedness():
    cases = [(5.0, 20.0, 1, 60.0), (4.0, 15.0, -1, 55.0), (7.0, 30.0, -1, 70.0)]
    strands = np.array([_helix(r, p, h, tilt, 180.0, spin=1.1 * i, phase=0.4 * i)
                        for i, (r, p, h, tilt) in enumerate(cases)])
    prior = np.array([_course(x) for x in strands])  # no curls, only the axis' depth
    fit = _fit(strands, prior)
    err = _depth_error(fit.depth, strands, mirror_free=False)
    for i, (r, _, h, _) in enumerate(cases):
        sl = slice(fit.pieces.offsets[i], fit.pieces.offsets[i + 1])
        assert np.all(fit.pieces.handedness[sl] == h)
        assert err[i] <= 0.1 * r


def test_mirror_image_strands_fit_to_mirror_image_depths():
    x = _helix(5.0, 18.0, 1, 70.0, 150.0, spin=0.3)
    mirror = x * [1.0, 1.0, -1.0]
    assert np.array_equal(x[:, :2], mirror[:, :2])  # the same projection ...
    a, b = _fit(x[None]), _fit(mirror[None])
    np.testing.assert_allclose(a.points[..., :2], b.points[..., :2])  # ... the same 2D fit
    np.testing.assert_allclose(np.abs(a.depth), np.abs(b.depth), atol=1e-6)  # z up to sign


def test_depth_error_within_a_tenth_of_the_radius_in_nine_cases_of_ten():
    rng = np.random.default_rng(7)
    cases, strands = [], []
    for _ in range(20):  # radii, pitches, tilts, both hands; one to four pieces
        r, p = rng.uniform(3.0, 10.0), rng.uniform(10.0, 40.0)
        h, tilt = int(rng.choice([1, -1])), rng.uniform(45.0, 90.0)
        cases.append(r)
        strands.append(_helix(r, p, h, tilt, rng.uniform(80.0, 220.0), spin=rng.uniform(0, 6),
                              phase=rng.uniform(0, 6)))
    strands = np.array(strands)
    fit = _fit(strands)
    ratio = _depth_error(fit.depth, strands) / np.array(cases)
    assert np.mean(ratio <= 0.1) >= 0.9, np.round(ratio, 3)


def test_a_helix_seen_along_its_axis_keeps_the_prior_depth():
    x = _helix(6.0, 15.0, 1, 5.0, 120.0)  # nearly a circle in the image: depth unobservable
    prior = x[:, 2] - x[0, 2]
    fit = _fit(x[None], prior[None])
    pc = fit.pieces
    assert pc.fallback.all()
    np.testing.assert_allclose(fit.depth[0], prior, atol=0.5)


# ----------------------------------------------------------------------------------------------
# Straight strands, two pieces, G1
# ----------------------------------------------------------------------------------------------


def test_a_straight_strand_stays_straight_at_the_prior_depth():
    t = np.linspace(0.0, 150.0, 100)[:, None]
    direction = np.array([0.3, 0.8, 0.52])
    x = t * direction / np.linalg.norm(direction)
    fit = _fit(x[None], (x[:, 2] - x[0, 2])[None])
    pc = fit.pieces
    assert len(pc) <= 2
    assert np.all(pc.curvature * pc.length < 0.05)  # under 3 degrees of turning
    assert np.all(pc.pitch_angle > 85.0)
    pts = fit.points[0].astype(np.float64)
    line = pts[-1] - pts[0]
    off = np.cross(pts - pts[0], line / np.linalg.norm(line))
    assert np.abs(off).max() < 0.05  # mm from the straight line
    np.testing.assert_allclose(pts[:, 2], x[:, 2] - x[0, 2], atol=1e-3)


def _joint_angles_deg(pieces, strand: int = 0) -> np.ndarray:
    """Angles (deg) between each fitted piece's end tangent and the next one's start tangent
    (the pieces' own helices, not differences of samples, which turn with the curl)."""
    sl = slice(pieces.offsets[strand], pieces.offsets[strand + 1])
    frame, k, t = pieces.frame[sl], pieces.curvature[sl], pieces.torsion[sl]
    _, tan = helix_element(pieces.length[sl], k, t)
    end = np.einsum("pij,pj->pi", frame, tan)[:-1]
    start = frame[1:, :, 2]
    return np.degrees(np.arccos(np.clip(np.sum(end * start, axis=1), -1.0, 1.0)))


def test_a_handedness_change_gives_a_boundary_there_and_a_smooth_joint():
    r, pitch = 5.0, 20.0
    k, t = helix_curvature(r, pitch), helix_torsion(r, pitch, 1)
    frame = _rot([np.radians(-80.0), 0.0, 0.0])  # the coil runs across the image
    x = _element_strand([(110.0, k, t), (110.0, k, -t)], frame, n=200)
    fit = _fit(x[None])
    pc = fit.pieces
    true_cut = 0.5  # of the arc length; in 2D, where the 2D length is halved
    seg = np.linalg.norm(np.diff(x[:, :2], axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    arc = np.linspace(0.0, 1.0, len(x))
    cut_2d = np.interp(true_cut, arc, cum)
    cuts = pc.span[1:, 0]
    assert np.min(np.abs(cuts - cut_2d)) * seg.sum() * SCALE < 25.0  # px
    before = pc.span[:, 1] <= cut_2d + 0.01
    after = pc.span[:, 0] >= cut_2d - 0.01
    sign = _mirror_sign(fit.depth, x[None])[0]
    assert np.all(pc.handedness[before] * sign == 1)
    assert np.all(pc.handedness[after] * sign == -1)
    assert len(pc) >= 2 and np.all(_joint_angles_deg(pc) < 3.0)
    assert _depth_error(fit.depth, x[None])[0] <= 0.1 * r


# ----------------------------------------------------------------------------------------------
# Cameras, frame H, outputs
# ----------------------------------------------------------------------------------------------


def _in_frame_h(camera, strands_cam):
    """Camera-plane strands placed in front of a camera, as frame-H points."""
    offset = np.array([20.0, -40.0, 0.0])
    return camera.from_camera(strands_cam + offset + np.array([0.0, 0.0, camera.t[2]]))


def _cameras():
    rot = camera_rotation(15.0, 5.0, 0.0)
    weak = WeakPerspectiveCamera(rot, [0.0, 0.0, 600.0], SCALE, 512.0, 512.0, 1024, 1024)
    k = [[1500.0, 0.0, 512.0], [0.0, 1500.0, 512.0], [0.0, 0.0, 1.0]]
    return weak, PinholeCamera(k, rot, [0.0, 0.0, 600.0], 1024, 1024)


@pytest.mark.parametrize("which", [0, 1])
def test_fit_helices_reprojects_within_a_pixel_and_keeps_the_root(which):
    camera = _cameras()[which]
    strands_cam = np.array([_helix(5.0, 20.0, 1, 80.0, 150.0, spin=0.4),
                            _helix(7.0, 28.0, -1, 65.0, 150.0, spin=2.0)])
    pts = _in_frame_h(camera, strands_cam)
    uv, z = camera.project(pts)
    prior = camera.unproject(uv, np.mean(z, axis=1, keepdims=True) + 0 * z)  # flat depth
    fit = fit_helices(prior, camera, uv=uv)
    assert fit.fitted.all()
    np.testing.assert_allclose(fit.points[:, 0], prior[:, 0], atol=1e-4)
    err = reprojection_error(fit.points, camera, uv)
    assert np.sqrt(np.mean(err**2)) < 1.0 and err.max() < 2.0
    depth = fit.depth - fit.depth[:, :1]
    rel = _depth_error(depth, np.concatenate([strands_cam[..., :2], z[..., None]], axis=2))
    assert np.all(rel <= 0.1 * np.array([5.0, 7.0]))
    seg = np.linalg.norm(np.diff(fit.points, axis=1), axis=2)
    assert np.abs(seg / seg.mean(axis=1, keepdims=True) - 1).max() < 0.02  # resampled
    assert np.all(np.isin(fit.pieces.strand, [0, 1]))
    np.testing.assert_allclose(np.linalg.norm(fit.pieces.axis, axis=1), 1.0, atol=1e-9)


@pytest.mark.parametrize("which", [0, 1])
def test_on_prior_course_keeps_the_curls_and_takes_the_priors_course(which):
    # Coils whose axes leave the image plane by 30-45 deg: their depth drifts by 60-100 mm
    # along the strand. The prior knows only the projection, at one depth.
    camera = _cameras()[which]
    radii = np.array([5.0, 7.0])
    strands_cam = np.array([_helix(5.0, 20.0, 1, 60.0, 160.0, spin=0.4),
                            _helix(7.0, 28.0, -1, 45.0, 160.0, spin=2.0)])
    uv, z = camera.project(_in_frame_h(camera, strands_cam))
    prior = camera.unproject(uv, np.mean(z, axis=1, keepdims=True) + 0 * z)
    fit = fit_helices(prior, camera, uv=uv)
    _, flat = camera.project(prior)
    assert np.all(np.ptp(fit.depth - flat, axis=1) > 40.0)  # the helices' own course
    on = on_prior_course(fit, prior, camera, uv=uv)
    off = on.depth - flat
    # The course is the prior's: what is left of the depth is the curls, within a diameter.
    assert np.all(np.abs(off).max(axis=1) <= 2.0 * radii + 0.5)
    assert np.all(np.ptp(off, axis=1) >= radii)  # ... and the curls are still there
    # The ends of every curly piece are at the prior's depth (linear between samples).
    pc = fit.pieces
    frac = np.concatenate([np.zeros((2, 1)), np.cumsum(np.linalg.norm(
        np.diff(uv, axis=1), axis=2), axis=1)], axis=1)
    frac /= frac[:, -1:]
    for p in np.flatnonzero(~pc.fallback):
        for f in pc.span[p]:
            assert abs(np.interp(f, frac[pc.strand[p]], off[pc.strand[p]])) < 0.5
    # The projection and the roots are kept; the strands come back uniform in arc length.
    np.testing.assert_allclose(on.points[:, 0], prior[:, 0], atol=1e-4)
    err = reprojection_error(on.points, camera, uv)
    assert np.sqrt(np.mean(err**2)) < 1.0
    seg = np.linalg.norm(np.diff(on.points, axis=1), axis=2)
    assert np.abs(seg / seg.mean(axis=1, keepdims=True) - 1).max() < 0.02
    np.testing.assert_array_equal(on.rms_px, fit.rms_px)


def test_on_prior_course_leaves_fallback_strands_at_the_prior():
    camera = _cameras()[0]
    t = np.linspace(0.0, 150.0, 100)[:, None]
    straight = t * np.array([0.3, 0.8, 0.52]) / np.linalg.norm([0.3, 0.8, 0.52])
    pts = _in_frame_h(camera, np.array([straight, _helix(5.0, 20.0, 1, 80.0, 120.0)]))
    pts[1, 10] = np.nan  # not fitted
    fit = fit_helices(pts, camera)
    assert fit.fitted.tolist() == [True, False] and fit.pieces.fallback.all()
    on = on_prior_course(fit, pts, camera)
    _, z = camera.project(pts[:1])
    np.testing.assert_allclose(on.depth[0], z[0], atol=1e-3)
    np.testing.assert_array_equal(on.points[1], pts[1].astype(np.float32))


def test_invalid_strands_come_back_unchanged():
    camera = _cameras()[0]
    pts = _in_frame_h(camera, np.array([_helix(5.0, 20.0, 1, 80.0, 120.0)] * 3))
    pts[2, 10] = np.nan
    fit = fit_helices(pts, camera, valid=np.array([True, False, True]))
    np.testing.assert_array_equal(fit.fitted, [True, False, False])
    np.testing.assert_array_equal(fit.points[1], pts[1].astype(np.float32))
    assert np.all(fit.pieces.strand == 0)
    np.testing.assert_array_equal(np.diff(fit.pieces.offsets) > 0, [True, False, False])


def test_deterministic_and_piece_parameters_serialise():
    x = np.array([_helix(5.0, 20.0, 1, 70.0, 150.0), _helix(4.0, 14.0, -1, 85.0, 100.0)])
    a, b = _fit(x), _fit(x)
    np.testing.assert_array_equal(a.points, b.points)
    d = json.loads(json.dumps(a.pieces.to_dict()))
    assert d["offsets"][-1] == len(a.pieces) == len(d["radius"])
    assert np.all(np.array(d["turns"]) > 0)
    frame = np.array(d["frame"])
    np.testing.assert_allclose(frame @ np.swapaxes(frame, 1, 2), np.broadcast_to(np.eye(3),
                               frame.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(frame), 1.0, atol=1e-9)


def test_short_projections_are_not_fitted():
    x = np.zeros((1, 50, 3))
    x[0, :, 2] = np.linspace(0.0, 100.0, 50)  # pointing at the camera: a dot in the image
    x[0, :, 0] = np.linspace(0.0, 2.0, 50)
    fit = _fit(x, x[..., 2])
    assert not fit.fitted[0] and len(fit.pieces) == 0
    np.testing.assert_allclose(fit.depth[0], x[0, :, 2], atol=1e-5)


def test_params_reach_the_fit():
    x = _helix(5.0, 20.0, 1, 80.0, 200.0)[None]
    coarse = _fit(x, params=HelixFitParams(merge_rms_px=0.0, split_px=1e9))
    fine = _fit(x)
    assert len(coarse.pieces) > len(fine.pieces)  # nothing merges at epsilon 0
