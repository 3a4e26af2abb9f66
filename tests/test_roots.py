"""Tests of the scalp roots: count, symmetry, Poisson spacing, placement, normals, uv."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hairgraph.hair.head import build_standard_head, scalp_coordinates
from hairgraph.hair.roots import _greedy_mis, scalp_roots

M = np.array([-1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def head():
    return build_standard_head(4.0)


@pytest.fixture(scope="module")
def roots(head):
    return scalp_roots(head, count=3000, seed=0)


@pytest.mark.parametrize("count", [2, 999, 3000, 10000])
def test_exact_count_and_symmetry(head, count):
    r = scalp_roots(head, count=count, seed=1)
    assert r.positions.shape == (count, 3) and r.positions.dtype == np.float32
    assert r.normals.shape == (count, 3) and r.uv.shape == (count, 2)
    assert r.face_index.shape == (count,) and r.mirror.shape == (count,)
    p = r.positions.astype(np.float64)
    assert np.array_equal(np.sort(r.mirror), np.arange(count))  # a permutation
    assert np.array_equal(r.mirror[r.mirror], np.arange(count))  # an involution
    assert np.abs(p[r.mirror] - p * M).max() <= 1e-5
    fixed = r.mirror == np.arange(count)
    assert np.all(p[fixed, 0] == 0.0)  # only midline roots are their own mirror
    assert np.all(np.abs(p[~fixed, 0]) > 0.0)
    assert np.abs(r.normals[r.mirror] - r.normals * M).max() < 1e-6


def test_poisson_spacing(roots):
    p = roots.positions.astype(np.float64)
    d, _ = cKDTree(p).query(p, k=2)
    nn = d[:, 1]
    assert nn.min() >= roots.radius_mm - 1e-4
    assert nn.min() >= 0.6 * nn.mean()
    assert nn.max() < 2.5 * nn.mean()  # no big holes either


def test_roots_lie_on_scalp_faces(head, roots):
    assert head.scalp_faces[roots.face_index].all()
    v = head.vertices.astype(np.float64)
    tri = v[head.faces[roots.face_index]]
    p = roots.positions.astype(np.float64)
    e1, e2, w = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], p - tri[:, 0]
    n = np.cross(e1, e2)
    assert np.abs(np.einsum("ij,ij->i", w, n) / np.linalg.norm(n, axis=1)).max() < 1e-3
    # barycentric coordinates inside the triangle
    g = np.stack([np.einsum("ij,ij->i", a, b) for a, b in ((e1, e1), (e1, e2), (e2, e2))], 1)
    r1, r2 = np.einsum("ij,ij->i", w, e1), np.einsum("ij,ij->i", w, e2)
    det = g[:, 0] * g[:, 2] - g[:, 1] ** 2
    b1 = (g[:, 2] * r1 - g[:, 1] * r2) / det
    b2 = (g[:, 0] * r2 - g[:, 1] * r1) / det
    tol = 1e-4
    assert np.all((b1 >= -tol) & (b2 >= -tol) & (b1 + b2 <= 1 + tol))


def test_normals_point_outward(head, roots):
    n = roots.normals.astype(np.float64)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    v = head.vertices.astype(np.float64)
    tri = v[head.faces[roots.face_index]]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", n, fn).min() > 0.5
    centre = np.array([0.0, 30.0, -5.0])  # inside the braincase
    assert np.all(np.einsum("ij,ij->i", n, roots.positions - centre) > 0)


def test_uv_definition_and_mirror(roots):
    uv = roots.uv.astype(np.float64)
    assert np.allclose(uv, scalp_coordinates(roots.positions), atol=1e-5)
    phi, psi = uv[:, 0], uv[:, 1]
    assert np.all((phi > -np.pi) & (phi <= np.pi)) and np.all((psi >= 0) & (psi <= np.pi))
    m = roots.mirror
    off = np.abs(phi) < np.pi - 1e-6
    assert np.allclose(phi[m][off], -phi[off], atol=1e-6) and np.allclose(psi[m], psi)
    p = roots.positions
    low = psi > 0.8  # away from the crown, where phi turns around the axis
    assert np.all(p[low & (np.abs(phi) < 0.3), 2] > 40.0)  # phi ~ 0: toward the face
    assert np.all(p[low & (np.abs(phi) > 2.8), 2] < -40.0)  # phi ~ pi: the back of the head
    assert np.all(p[low & (phi > 1.2) & (phi < 1.9), 0] > 30.0)  # phi ~ pi/2: subject's left
    assert p[psi.argmin(), 1] > 120.0  # psi ~ 0: the crown


def test_uniform_density(head, roots):
    # the share of roots on the top half of the scalp matches its share of area
    v = head.vertices.astype(np.float64)
    tri = v[head.faces[head.scalp_faces]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    y_split = np.median(roots.positions[:, 1])
    top_area = area[tri.mean(axis=1)[:, 1] > y_split].sum() / area.sum()
    assert top_area == pytest.approx(0.5, abs=0.05)


def test_deterministic_from_seed(head):
    a, b = scalp_roots(head, 1500, seed=7), scalp_roots(head, 1500, seed=7)
    c = scalp_roots(head, 1500, seed=8)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.mirror, b.mirror)
    assert not np.array_equal(a.positions, c.positions)


def test_greedy_mis_matches_sequential_greedy():
    rng = np.random.default_rng(5)
    n = 300
    p = rng.random((n, 2))
    pairs = cKDTree(p).query_pairs(0.08, output_type="ndarray")
    prio = rng.permutation(n).astype(float)
    got = _greedy_mis(n, pairs[:, 0], pairs[:, 1], prio)
    nbr = [set() for _ in range(n)]
    for i, j in pairs:
        nbr[i].add(j)
        nbr[j].add(i)
    want = np.zeros(n, bool)
    for i in np.argsort(prio):
        want[i] = not any(want[j] for j in nbr[i])
    assert np.array_equal(got, want)


def test_bad_count_raises(head):
    with pytest.raises(ValueError, match="count"):
        scalp_roots(head, count=1)


def _with_scalp(head, keep):
    import dataclasses

    return dataclasses.replace(head, scalp_faces=keep)


def test_a_head_without_scalp_is_a_data_error(head):
    from hairgraph.errors import DataError
    from hairgraph.hair.roots import RootsError

    with pytest.raises(RootsError, match="no scalp faces") as err:
        scalp_roots(_with_scalp(head, np.zeros_like(head.scalp_faces)), count=10)
    assert isinstance(err.value, DataError)


def test_a_tiny_scalp_still_gets_its_roots(head):
    """The Poisson radius follows the scalp area, so even one face takes the roots."""
    keep = np.zeros_like(head.scalp_faces)
    keep[np.flatnonzero(head.scalp_faces)[:3]] = True
    roots = scalp_roots(_with_scalp(head, keep), count=400)
    assert len(roots.positions) == 400
