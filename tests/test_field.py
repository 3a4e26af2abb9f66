"""Tests for hairgraph.hair.field: splat, harmonic fill, occupancy, mirroring, previews,
packed arrays. Synthetic strands with known analytic flows."""

import io

import numpy as np
import pytest

from hairgraph.hair.field import (
    OrientationField,
    downsample_field,
    field_from_strands,
    harmonic_fill,
    mirror_field,
    normalize,
    occupancy_from_known,
    splat_strands,
)
from hairgraph.hair.grid import Grid

from synthetic import helix_flow, helix_strands  # noqa: E402


@pytest.fixture(scope="module")
def helix_field():
    pts = helix_strands(1500)
    grid = Grid.around(pts, 2.0)
    return pts, field_from_strands(pts, None, grid)


def _angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def test_field_of_helical_strands_is_within_5_degrees_inside_occupancy(helix_field):
    _, f = helix_field
    occ = f.occupancy
    assert occ.sum() > 40_000
    centres = f.grid.voxel_centres()[occ]
    err = _angles_deg(f.direction[occ], helix_flow(centres))
    assert err.max() < 5.0
    assert err.mean() < 1.0
    # The field is unit wherever it is defined and the known set lies inside the volume.
    np.testing.assert_allclose(np.linalg.norm(f.direction[occ], axis=-1), 1.0, atol=1e-5)
    assert not (f.known & ~occ).any()


def test_occupancy_hugs_the_strands(helix_field):
    pts, f = helix_field
    g = f.grid
    idx = np.rint(g.world_to_index(pts.reshape(-1, 3))).astype(int)
    assert f.occupancy[idx[:, 0], idx[:, 1], idx[:, 2]].mean() > 0.99
    c = g.voxel_centres()
    r = np.hypot(c[..., 0], c[..., 2])
    # Strands live in 30 <= r <= 60: occupancy stays within a few voxels of that shell.
    assert not f.occupancy[(r < 30 - 6) | (r > 60 + 6)].any()


def test_splat_single_segment_known_weights():
    g = Grid(origin=[0.0, 0.0, 0.0], spacing=2.0, dims=[4, 4, 4])
    # One 1 mm segment whose midpoint is the centre of voxel (1, 2, 1): weight length / h.
    seg = np.array([[[2.0, 3.5, 2.0], [2.0, 4.5, 2.0]]])
    V, W = splat_strands(seg, None, g)
    assert W.sum() == pytest.approx(0.5)
    assert W[1, 2, 1] == pytest.approx(0.5)
    np.testing.assert_allclose(V[1, 2, 1], [0.0, 0.5, 0.0], atol=1e-6)
    # A 3 mm segment is cut into pieces of at most h = 2 mm: total weight = length / h.
    V, W = splat_strands(np.array([[[1.0, 1.0, 1.0], [4.0, 1.0, 1.0]]]), None, g)
    assert W.sum() == pytest.approx(1.5)
    np.testing.assert_allclose(V.sum(axis=(0, 1, 2)), [1.5, 0.0, 0.0], atol=1e-5)
    # Half-voxel pieces on request give the same density per mm, twice the weight per mm.
    V, W = splat_strands(np.array([[[1.0, 1.0, 1.0], [4.0, 1.0, 1.0]]]), None, g,
                         max_piece_mm=1.0)
    assert W.sum() == pytest.approx(3.0)


def reference_splat(points, grid):
    """The directed splat written with numpy (np.bincount over the 8 corners of every piece;
    the library's implementation until the compiled one): the oracle of the kernel."""
    from hairgraph.hair.grid import cell_of, corner_offsets, trilinear_weights

    a, b = points[:, :-1].reshape(-1, 3), points[:, 1:].reshape(-1, 3)
    d = b - a
    length = np.linalg.norm(d, axis=1)
    a, d, length = a[length > 1e-9], d[length > 1e-9], length[length > 1e-9]
    k = np.maximum(np.ceil(length / grid.spacing), 1).astype(np.int64)
    seg = np.repeat(np.arange(a.shape[0]), k)
    t = (np.arange(seg.size) - (np.cumsum(k) - k)[seg] + 0.5) / k[seg]
    mid, tangent = a[seg] + t[:, None] * d[seg], (d / length[:, None])[seg]
    amount = (length / k)[seg] / grid.spacing
    base, frac, inside = cell_of(grid.dims, grid.world_to_index(mid))
    w = trilinear_weights(frac[inside]) * amount[inside, None]
    idx = (base[inside, None] + corner_offsets(grid.dims)).ravel()
    weight = np.bincount(idx, weights=w.ravel(), minlength=grid.size)
    vec = np.stack([np.bincount(idx, weights=(w * tangent[inside, c:c + 1]).ravel(),
                                minlength=grid.size) for c in range(3)], axis=1)
    return vec.reshape(grid.shape + (3,)), weight.reshape(grid.shape)


def test_splat_matches_the_numpy_reference():
    rng = np.random.default_rng(4)
    pts = np.cumsum(rng.normal(0.0, 1.7, (300, 40, 3)), axis=1) + rng.uniform(-20, 20, (300, 1, 3))
    g = Grid(origin=[-30.0, -32.0, -28.0], spacing=2.0, dims=[28, 30, 26])  # strands leave it
    vec, weight = splat_strands(pts, None, g)
    ref_vec, ref_weight = reference_splat(pts, g)
    total = np.linalg.norm(np.diff(pts, axis=1), axis=-1).sum() / g.spacing
    assert 0.2 * total < ref_weight.sum() < 0.95 * total  # some pieces fall outside the grid
    np.testing.assert_allclose(weight, ref_weight, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(vec, ref_vec, rtol=1e-5, atol=1e-5)


def test_splat_ragged_matches_fixed_and_does_not_join_strands():
    g = Grid(origin=[-10.0, -10.0, -10.0], spacing=2.0, dims=[11, 11, 11])
    a = np.stack([np.linspace(-6, 6, 7), np.full(7, -4.0), np.zeros(7)], axis=1)
    b = np.stack([np.full(7, 3.0), np.linspace(6, -6, 7), np.full(7, 5.0)], axis=1)
    fixed = splat_strands(np.stack([a, b]), None, g)
    ragged = splat_strands(np.concatenate([a, b]), np.array([7, 7]), g)
    np.testing.assert_allclose(fixed[0], ragged[0], atol=1e-6)
    np.testing.assert_allclose(fixed[1], ragged[1], atol=1e-6)
    assert ragged[1].sum() == pytest.approx(12.0)  # 2 strands x 12 mm / h, no bridge segment
    with pytest.raises(ValueError):
        splat_strands(np.concatenate([a, b]), np.array([7, 8]), g)


def test_opposite_strands_cancel_and_are_not_known():
    g = Grid(origin=[-10.0, -10.0, -10.0], spacing=2.0, dims=[11, 11, 11])
    line = np.stack([np.zeros(21), np.linspace(-8, 8, 21), np.zeros(21)], axis=1)
    pts = np.stack([line, line[::-1]])
    f = field_from_strands(pts, None, g, diffusion="none")
    assert not f.known.any()
    assert f.coherence.max() < 1e-5
    g1 = field_from_strands(pts[:1], None, g, diffusion="none")
    assert g1.known[5, 5, 5] and g1.coherence[5, 5, 5] == pytest.approx(1.0)
    np.testing.assert_allclose(g1.direction[5, 5, 5], [0.0, 1.0, 0.0], atol=1e-6)


def test_harmonic_fill_reproduces_a_linear_function():
    g = Grid(origin=[0.0, 0.0, 0.0], spacing=1.0, dims=[14, 16, 18])
    c = g.voxel_centres()
    lin = np.stack([0.1 * c[..., 0] + 0.05 * c[..., 1], 0.03 * c[..., 2] - 1, 0.02 * c[..., 0]], -1)
    known = np.zeros(g.shape, bool)
    known[[0, -1]] = True
    known[:, [0, -1]] = True
    known[:, :, [0, -1]] = True
    known[7, 8, 9] = True  # an interior constraint as well
    filled, info = harmonic_fill(lin * known[..., None], known, band_vox=None, rtol=1e-6)
    assert info["converged"] and info["unknowns"] == (~known).sum()
    np.testing.assert_allclose(filled, lin, atol=1e-4)
    np.testing.assert_array_equal(filled[known], lin[known].astype(np.float32))


def test_harmonic_fill_between_two_planes_is_linear_and_band_uses_nearest():
    known = np.zeros((12, 4, 4), bool)
    known[0] = known[11] = True
    vals = np.zeros((12, 4, 4, 1))
    vals[11] = 1.0
    filled, _ = harmonic_fill(vals, known, band_vox=None, rtol=1e-6)
    np.testing.assert_allclose(filled[:, 1, 2, 0], np.arange(12) / 11, atol=1e-4)
    # With a 2-voxel band the middle voxels (beyond the band) keep the nearest known value.
    banded, info = harmonic_fill(vals, known, band_vox=2.0, rtol=1e-6)
    assert info["unknowns"] == 4 * 16
    np.testing.assert_allclose(banded[4, :, :, 0], 0.0)
    np.testing.assert_allclose(banded[7, :, :, 0], 1.0)


def test_occupancy_closes_gaps_fills_holes_and_removes_head():
    known = np.zeros((30, 30, 30), bool)
    known[5:25, 5:25, [5, 10]] = True  # two layers 4 voxels apart: the closing bridges them
    occ = occupancy_from_known(known)
    assert occ[15, 15, 5:11].all()
    assert not occ[15, 15, 14] and not occ[2, 15, 7]
    shell = np.zeros((30, 30, 30), bool)
    shell[5:25, 5:25, 5:25] = True
    shell[7:23, 7:23, 7:23] = False
    filled = occupancy_from_known(shell, dilate_vox=0, erode_vox=0)
    assert filled[15, 15, 15]
    head = np.zeros_like(shell)
    head[10:20, 10:20, 10:20] = True
    assert not occupancy_from_known(shell, head_inside=head)[15, 15, 15]


def test_mirror_field_is_the_flip_and_an_involution(helix_field):
    _, f = helix_field
    m = mirror_field(f)
    np.testing.assert_array_equal(m.occupancy, f.occupancy[::-1])
    np.testing.assert_array_equal(m.direction[..., 0], -f.direction[::-1, ..., 0])
    np.testing.assert_array_equal(m.direction[..., 1:], f.direction[::-1, ..., 1:])
    # F'(p) = M F(M p) at arbitrary points (the grid is symmetric about x = 0).
    rng = np.random.default_rng(3)
    p = rng.uniform(f.grid.origin, f.grid.upper, size=(300, 3))
    mp = p * [-1, 1, 1]
    np.testing.assert_allclose(
        f.grid.trilinear(m.direction, p), f.grid.trilinear(f.direction, mp) * [-1, 1, 1], atol=1e-6
    )
    twice = mirror_field(m)
    np.testing.assert_array_equal(twice.direction, f.direction)
    np.testing.assert_array_equal(twice.known, f.known)
    asym = Grid(origin=[0.0, 0.0, 0.0], spacing=2.0, dims=[4, 4, 4])
    z = np.zeros(asym.shape, bool)
    with pytest.raises(ValueError):
        mirror_field(OrientationField(asym, np.zeros(asym.shape + (3,), np.float32), z, z, z * 0.0))


@pytest.mark.parametrize(("diffusion", "max_deg", "mean_deg"),
                         [("harmonic", 0.1, 0.01), ("coarse_to_fine", 0.5, 0.02)])
def test_field_of_mirrored_strands_equals_mirrored_field(helix_field, diffusion, max_deg,
                                                          mean_deg):
    # The full solve converges to the mirror-symmetric answer; the coarse-to-fine fill's
    # sweeps visit voxels in one order, so the mirrored volume relaxes a little differently.
    pts, f = helix_field
    pts = pts[:400]
    f = field_from_strands(pts, None, f.grid, diffusion=diffusion)
    fm = field_from_strands(pts * np.float32([-1, 1, 1]), None, f.grid, diffusion=diffusion)
    m = mirror_field(f)
    np.testing.assert_array_equal(fm.known, m.known)
    np.testing.assert_array_equal(fm.occupancy, m.occupancy)
    occ = m.occupancy
    err = _angles_deg(fm.direction[occ], m.direction[occ])
    assert err.max() < max_deg and err.mean() < mean_deg


def test_downsample_field_uniform_and_occupancy_rules():
    g = Grid.around(np.array([[-20.0, -20.0, -20.0], [20.0, 20.0, 20.0]]), 2.0)
    d = np.zeros(g.shape + (3,), np.float32)
    d[..., 2] = 1.0
    occ = np.zeros(g.shape, bool)
    occ[:, :, : g.shape[2] // 2 + 1] = True  # half the volume plus one slice
    f = OrientationField(g, d, occ, occ.copy(), np.ones(g.shape, np.float32))
    c = downsample_field(f, 4)
    assert c.grid == g.downsample(4)
    np.testing.assert_allclose(c.direction[..., 2], 1.0)
    nz = c.grid.shape[2]
    assert c.occupancy[:, :, : nz // 2].all() and not c.occupancy[:, :, nz // 2 :].any()
    anyc = downsample_field(f, 4, occupancy="any")
    assert anyc.occupancy[:, :, nz // 2].all()
    assert mirror_field(c).direction.shape == c.direction.shape  # coarse grid stays symmetric


def test_packed_arrays_roundtrip_through_savez(helix_field):
    _, f = helix_field
    arrays = f.to_arrays()
    assert arrays["direction"].dtype == np.int8
    assert np.all(arrays["crop_shape"] <= f.grid.dims)
    bio = io.BytesIO()
    np.savez_compressed(bio, **arrays)
    bio.seek(0)
    with np.load(bio) as z:
        back = OrientationField.from_arrays(z)
    assert back.grid == f.grid
    np.testing.assert_array_equal(back.occupancy, f.occupancy)
    np.testing.assert_array_equal(back.known, f.known)
    occ = f.occupancy
    assert _angles_deg(back.direction[occ], f.direction[occ]).max() < 0.6
    np.testing.assert_allclose(back.coherence[occ], f.coherence[occ], atol=0.5 / 255 + 1e-6)
    del arrays["known"]
    with pytest.raises(ValueError, match="known"):
        OrientationField.from_arrays(arrays)


def test_normalize_handles_zero_vectors():
    v = np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(normalize(v), [[0.6, 0.0, 0.8], [0.0, 0.0, 0.0]])
