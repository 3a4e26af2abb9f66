"""Tests of the standard head: mesh topology, symmetry, proportions, landmarks, scalp, SDFs."""

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from hairgraph.hair import head as H

M = np.array([-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def head():
    return H.build_standard_head(4.0)


@pytest.fixture(scope="module")
def sdf(head):
    return H.head_sdf_grid(head, spacing_mm=2.0, pad_mm=30.0)


def _verts(head):
    return head.vertices.astype(np.float64)


# --- topology -------------------------------------------------------------------------------


def test_watertight_single_genus0_surface(head):
    f = head.faces.astype(np.int64)
    directed = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    undirected, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert np.all(counts == 2), "every edge must be shared by exactly two faces"
    # consistent orientation: each directed edge appears once (its twin runs the other way)
    assert len(np.unique(directed, axis=0)) == len(directed)
    v = len(head.vertices)
    assert v - len(undirected) + len(f) == 2
    assert len(np.unique(f)) == v  # no unused vertex
    a = coo_matrix((np.ones(len(undirected)), undirected.T), shape=(v, v))
    assert connected_components(a, directed=False)[0] == 1
    assert head.vertices.dtype == np.float32 and head.faces.dtype == np.int32


def test_outward_orientation(head):
    v = _verts(head)
    tri = v[head.faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert volume > 3.0e6  # mm^3: a head and neck are ~5 litres
    # vertex normals agree with the implicit function's gradient (outward)
    g = H._implicit_gradient(v)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    dots = np.einsum("ij,ij->i", g, head.vertex_normals)
    assert np.mean(dots > 0.5) > 0.98
    assert np.allclose(np.linalg.norm(head.vertex_normals, axis=1), 1.0, atol=1e-5)


def test_exact_mirror_symmetry(head):
    v = _verts(head)
    mv = head.mirror_vertex
    assert np.array_equal(np.sort(mv), np.arange(len(v)))
    assert np.array_equal(mv[mv], np.arange(len(v)))
    assert np.abs(v[mv] - v * M).max() <= 1e-5
    assert np.all(v[mv == np.arange(len(v)), 0] == 0.0)  # fixed points lie on the plane
    assert np.abs(head.vertex_normals[mv] - head.vertex_normals * M).max() < 1e-5
    # faces map to faces, and the scalp labels are symmetric
    mf = head.mirror_face
    assert np.array_equal(np.sort(mv[head.faces], axis=1), np.sort(head.faces[mf], axis=1))
    assert np.array_equal(head.scalp_faces, head.scalp_faces[mf])


def test_feature_boxes_do_not_change_the_surface(monkeypatch):
    # head_implicit evaluates each feature only inside its box: inflating every box must not
    # change the field near the surface
    rng = np.random.default_rng(6)
    p = rng.uniform([-100.0, -210.0, -110.0], [100.0, 135.0, 130.0], size=(300_000, 3))
    a = H.head_implicit(p)
    monkeypatch.setattr(H, "_GROW", 40.0)
    b = H.head_implicit(p)
    near = np.abs(b) < 3.0
    assert near.sum() > 1000
    assert np.abs(a[near] - b[near]).max() < 1e-9
    assert np.array_equal(np.sign(a), np.sign(b))


def test_deterministic():
    a, b = H.build_standard_head(5.0), H.build_standard_head(5.0)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert np.array_equal(a.scalp_faces, b.scalp_faces)


def test_bad_resolution_raises():
    with pytest.raises(ValueError, match="resolution_mm"):
        H.build_standard_head(0.1)


def test_face_budget(head):
    assert 10_000 <= len(head.faces) <= 30_000


# --- proportions ----------------------------------------------------------------------------


def test_adult_dimensions(head):
    v = _verts(head)
    breadth = 2 * np.abs(v[v[:, 1] > 45.0, 0]).max()  # above the ears
    assert 140.0 <= breadth <= 160.0
    brow = (np.abs(v[:, 0]) < 5) & (v[:, 1] > 25) & (v[:, 1] < 50)
    length = v[brow, 2].max() - v[:, 2].min()  # glabella to the back of the head
    assert 185.0 <= length <= 205.0
    assert 215.0 <= head.top_y - head.chin_y <= 245.0  # vertex to chin
    assert head.top_y == pytest.approx(v[:, 1].max())
    # ears stick out beyond the skull
    assert np.abs(v[:, 0]).max() > breadth / 2 + 4.0
    # neck: ~110 mm across, going down ~100 mm below the chin, closed (watertight) at the end
    for y in (head.chin_y - 30.0, head.chin_y - 80.0):
        ring = v[np.abs(v[:, 1] - y) < 3.0]
        assert 100.0 <= np.ptp(ring[:, 0]) <= 120.0
        assert 100.0 <= np.ptp(ring[:, 2]) <= 125.0
    assert 85.0 <= head.chin_y - v[:, 1].min() <= 120.0


def test_head_features_read_as_a_face(head):
    v = _verts(head)
    lm = head.landmarks.astype(np.float64)
    # the nose is the most forward part of the head, and its tip is the most forward landmark
    assert lm[:, 2].argmax() == 30
    tip = v[v[:, 2].argmax()]
    assert np.linalg.norm(tip - lm[30]) < 10.0
    # eyes sit in sockets behind the brow ridge and the nose tip
    assert np.all(head.eye_centers[:, 2] < lm[[19, 24], 2].min() - 3.0)
    assert np.all(head.eye_centers[:, 2] < lm[30, 2] - 25.0)
    # vertical order: brows above eyes above nose tip above mouth above chin
    ys = [lm[17:27, 1].mean(), lm[36:48, 1].mean(), lm[30, 1], lm[48:68, 1].mean(), lm[8, 1]]
    assert np.all(np.diff(ys) < 0)
    assert 55.0 <= np.linalg.norm(head.eye_centers[1] - head.eye_centers[0]) <= 70.0
    assert 120.0 <= head.face_width_mm <= 160.0
    assert head.face_width_mm == pytest.approx(np.linalg.norm(lm[16] - lm[0]), rel=1e-5)
    assert head.chin_y == pytest.approx(lm[8, 1], abs=1e-3)


# --- landmarks ------------------------------------------------------------------------------


def test_landmarks_on_surface_and_mirror_paired(head):
    lm = head.landmarks.astype(np.float64)
    assert lm.shape == (68, 3) and len(head.landmark_names) == 68
    assert len(set(head.landmark_names)) == 68
    d = H._mesh_distance(_verts(head), head.faces.astype(np.int64), lm)
    assert d.max() < 1e-3
    mirror = H.LANDMARK_MIRROR
    assert np.array_equal(mirror[mirror], np.arange(68))
    assert np.abs(lm[mirror] - lm * M).max() < 1e-5
    assert set(np.flatnonzero(mirror == np.arange(68))) == {8, 27, 28, 29, 30, 33, 51, 57, 62, 66}
    # iBUG sides: the subject's right (x < 0) comes first
    assert lm[0, 0] < 0 < lm[16, 0]
    assert lm[36, 0] < lm[39, 0] < 0 < lm[42, 0] < lm[45, 0]
    assert lm[48, 0] < 0 < lm[54, 0] and lm[17, 0] < lm[21, 0] < 0
    assert head.eye_centers[0, 0] < 0 < head.eye_centers[1, 0]


def test_ray_hits_known_answer():
    verts = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]])
    faces = np.array([[0, 1, 2]])
    origins = np.array([[2.0, 3.0, 5.0], [8.0, 8.0, 5.0]])
    dirs = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, -1.0]])
    pts, idx = H.ray_hits(verts, faces, origins, dirs)
    assert np.allclose(pts[0], [2.0, 3.0, 0.0]) and idx[0] == 0
    assert idx[1] == -1 and np.isnan(pts[1]).all()


# --- scalp ----------------------------------------------------------------------------------


def test_scalp_region_is_a_natural_hairline(head):
    v = _verts(head)
    c = v[head.faces].mean(axis=1)
    sc = c[head.scalp_faces]
    lm = head.landmarks.astype(np.float64)
    tri = v[head.faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert 40_000.0 <= area[head.scalp_faces].sum() <= 80_000.0  # mm^2
    # forehead hairline 55-75 mm above the brows, nothing on the face
    brow_y = lm[[19, 24], 1].mean()
    front = sc[(np.abs(sc[:, 0]) < 20.0) & (sc[:, 2] > 0)]
    assert 55.0 <= front[:, 1].min() - brow_y <= 75.0
    assert np.all(sc[(sc[:, 2] > 50.0) & (np.abs(sc[:, 0]) < 45.0), 1] > brow_y + 50.0)
    # no hair on the ears: ears are what sticks out beyond |x| = 77 mm
    ear = v[np.abs(v[:, 0]) > 77.0]
    lo, hi = ear[:, 1:].min(axis=0), ear[:, 1:].max(axis=0)
    side = sc[np.abs(sc[:, 0]) > 55.0]
    in_ear_box = np.all((side[:, 1:] > lo) & (side[:, 1:] < hi), axis=1)
    assert not in_ear_box.any()
    assert np.any((np.abs(sc[:, 0]) > 55.0) & (sc[:, 1] > hi[0]))  # hair above the ears
    # sideburns in front of the ears come down to about the ear's middle
    sideburn = sc[(np.abs(sc[:, 0]) > 55.0) & (sc[:, 2] > hi[1]) & (sc[:, 2] < hi[1] + 30.0)]
    assert sideburn[:, 1].min() < 0.5 * (lo[0] + hi[0]) + 15.0
    # no hair on the neck: the nape hairline stays well above the chin level
    assert sc[:, 1].min() > head.chin_y + 40.0
    assert sc[:, 1].min() < 0.0  # but hair does grow at the nape, below the ear canals
    # the crown is hairy
    assert head.scalp_faces[c[:, 1].argmax()]


def test_scalp_boundary_follows_the_hairline_field(head):
    v = _verts(head)
    on_scalp = np.zeros(len(v), bool)
    off_scalp = np.zeros(len(v), bool)
    on_scalp[head.faces[head.scalp_faces].ravel()] = True
    off_scalp[head.faces[~head.scalp_faces].ravel()] = True
    boundary = on_scalp & off_scalp
    assert boundary.sum() > 100
    q = v[boundary]
    g = H.scalp_field(q)
    eps = 0.01
    grad = np.stack(
        [(H.scalp_field(q + e) - H.scalp_field(q - e)) / (2 * eps) for e in np.eye(3) * eps], 1
    )
    # the cut follows field = 0 to within a fraction of a millimetre (first-order distance)
    assert np.max(np.abs(g) / np.linalg.norm(grad, axis=1)) < 1.0
    g = H.scalp_field(v[head.faces].mean(axis=1))
    assert np.mean((g > 0) == head.scalp_faces) > 0.995


def test_scalp_coordinates_convention():
    c = H.SCALP_CENTER
    pts = c + np.array([[0, 0, 50.0], [50.0, 0, 0], [-50.0, 0, 0], [0, 0, -50.0], [0, 50.0, 0]])
    uv = H.scalp_coordinates(pts)
    assert np.allclose(uv[:4, 0], [0.0, np.pi / 2, -np.pi / 2, np.pi])
    assert np.allclose(uv[:4, 1], np.pi / 2) and np.isclose(uv[4, 1], 0.0)
    assert np.all(uv[:, 0] > -np.pi) and np.all(uv[:, 0] <= np.pi)


# --- SDF ------------------------------------------------------------------------------------


def test_sdf_sign_and_symmetry(head, sdf):
    d, _ = sdf.sample(np.array([[0.0, 20.0, 0.0], [0.0, head.top_y + 50.0, 0.0]]))
    assert d[0] < -50.0  # deep inside
    assert d[1] == pytest.approx(50.0, abs=1.5)  # outside the grid box: still a distance
    assert np.array_equal(np.flip(sdf.values, axis=0), sdf.values)
    # sign agrees with the implicit function away from the surface
    rng = np.random.default_rng(0)
    p = rng.uniform(sdf.origin, sdf.upper, size=(4000, 3))
    f = H.head_implicit(p)
    far = np.abs(f) > 2.0
    d, _ = sdf.sample(p[far])
    assert np.mean(np.sign(d) == np.sign(f[far])) > 0.999


def test_sdf_distances_near_surface(head, sdf):
    v = _verts(head)
    rng = np.random.default_rng(1)
    p = v[rng.choice(len(v), 600)] + rng.normal(0.0, 2.0, (600, 3))
    true = H._mesh_distance(v, head.faces.astype(np.int64), p)
    d, _ = sdf.sample(p)
    near = true < 3.5
    assert np.median(np.abs(np.abs(d[near]) - true[near])) < 0.15
    assert np.percentile(np.abs(np.abs(d[near]) - true[near]), 95) < 0.6


def test_sdf_gradient_unit_away_from_medial_axis(head, sdf):
    g = np.gradient(sdf.values.astype(np.float64), sdf.spacing)
    norm = np.sqrt(sum(c**2 for c in g))
    band = (sdf.values > 4.0) & (sdf.values < 20.0)  # outside, off the medial axis mostly
    assert np.median(norm[band]) == pytest.approx(1.0, abs=0.03)
    assert np.mean(np.abs(norm[band] - 1.0) < 0.15) > 0.9
    # sampled gradients are unit and point outward on the cranium
    top = _verts(head)
    top = top[top[:, 1] > 90.0]
    n = head.vertex_normals[_verts(head)[:, 1] > 90.0].astype(np.float64)
    d, grad = sdf.sample(top + 5.0 * n)
    assert np.allclose(np.linalg.norm(grad, axis=1), 1.0, atol=1e-6)
    assert np.mean(np.einsum("ij,ij->i", grad, n)) > 0.97
    assert np.abs(d - 5.0).max() < 0.7


def test_sdf_grid_sample_is_exact_on_a_linear_field():
    h = 1.5
    shape = (7, 8, 9)
    origin = np.array([-3.0, 2.0, 1.0])
    grad = np.array([0.6, -0.48, 0.64])  # unit
    ijk = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), axis=-1)
    values = ((origin + ijk * h) @ grad + 0.25).astype(np.float32)
    grid = H.SDFGrid(origin=origin, spacing=h, values=values)
    rng = np.random.default_rng(2)
    p = rng.uniform(grid.origin, grid.upper, size=(500, 3))
    d, g = grid.sample(p)
    assert np.allclose(d, p @ grad + 0.25, atol=1e-4)
    assert np.allclose(g, grad, atol=1e-4)
    outside = rng.uniform(grid.origin - 20.0, grid.upper + 20.0, size=(500, 3))
    for q in (p, outside):  # distance() is sample()'s distance, bit for bit
        np.testing.assert_array_equal(grid.distance(q), grid.sample(q)[0])


def test_head_sdf_grid_of_a_sphere():
    import pyvista as pv

    sphere = pv.Icosphere(radius=50.0, nsub=4)
    faces = sphere.faces.reshape(-1, 4)[:, 1:]
    mesh = H.StandardHead(
        vertices=np.asarray(sphere.points, dtype=np.float32),
        faces=faces.astype(np.int32),
        vertex_normals=np.zeros((sphere.n_points, 3), np.float32),
        scalp_faces=np.zeros(len(faces), bool),
        landmarks=np.zeros((68, 3), np.float32),
        landmark_names=H.LANDMARK_NAMES,
        mirror_vertex=np.arange(sphere.n_points),
        mirror_face=np.arange(len(faces)),
        eye_centers=np.zeros((2, 3), np.float32),
        face_width_mm=0.0,
        top_y=50.0,
        chin_y=-50.0,
    )
    grid = H.head_sdf_grid(mesh, spacing_mm=2.0, pad_mm=20.0)
    rng = np.random.default_rng(3)
    p = rng.uniform(-65.0, 65.0, size=(3000, 3))
    d, g = grid.sample(p)
    r = np.linalg.norm(p, axis=1)
    true = r - 50.0
    assert np.all(np.sign(d[np.abs(true) > 1.5]) == np.sign(true[np.abs(true) > 1.5]))
    near = np.abs(true) < 2.0  # interpolates nodes of the exact (point-to-triangle) band
    assert np.abs(d[near] - true[near]).max() < 0.3
    assert np.abs(d - true).max() < 1.6
    radial = np.einsum("ij,ij->i", g, p / r[:, None])
    assert np.mean(radial[r > 8.0] > 0.98) > 0.95


# --- body -----------------------------------------------------------------------------------


def test_body_sdf(head):
    # chest, neck, shoulder tip, and far down the back (long hair falls along it)
    inside = np.array([[0.0, -350.0, -30.0], [0.0, -200.0, -25.0], [165.0, -200.0, -32.0]])
    inside = np.vstack([inside, [[0.0, -650.0, -110.0]]])
    outside = np.array([[0.0, -300.0, 130.0], [150.0, -120.0, -30.0], [0.0, 0.0, 0.0]])
    outside = np.vstack([outside, [[0.0, -400.0, -140.0], [260.0, -300.0, -30.0]]])
    assert np.all(H.body_sdf(inside) < 0)
    assert np.all(H.body_sdf(outside) > 0)
    rng = np.random.default_rng(4)
    p = rng.uniform([-250.0, -500.0, -200.0], [250.0, -100.0, 200.0], size=(2000, 3))
    assert np.array_equal(H.body_sdf(p), H.body_sdf(p * M))
    # the body stays below the face and the skull; it continues the head's neck inside it
    v = _verts(head)
    assert np.all(H.body_sdf(v[v[:, 1] > head.chin_y + 15.0]) > 4.0)
    assert np.all(H.body_sdf(v[v[:, 1] > head.chin_y]) > 0.0)
    low_neck = v[v[:, 1] < head.chin_y - 60.0]
    assert np.all(H.body_sdf(low_neck) < 5.0)  # the neck's surface is near the body's
    # distances are metric near the surface: |grad| ~ 1
    eps = 1e-3
    q = p[np.abs(H.body_sdf(p)) < 20.0]
    g = np.stack(
        [(H.body_sdf(q + e) - H.body_sdf(q - e)) / (2 * eps) for e in np.eye(3) * eps], axis=1
    )
    assert np.median(np.linalg.norm(g, axis=1)) == pytest.approx(1.0, abs=0.1)
