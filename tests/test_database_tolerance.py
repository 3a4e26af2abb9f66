"""The database's field build (splat -> coarse-to-fine fill -> occupancy) against the full
2 mm harmonic solve it replaced, on three catalogue styles grown here (nothing committed):
directions within 2° (mean) inside the occupancy, occupancy IoU >= 0.98, and strands regrown
through either field within 1 mm (mean closest-point distance)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hairgraph.database import head_inside
from hairgraph.hair.field import field_from_strands
from hairgraph.hair.grid import Grid
from hairgraph.hair.grow import grow_strands
from hairgraph.hair.styles import CATALOGUE, generate_style

ROOTS, SAMPLES = 3000, 60
STYLES = ("pixie", "long_wavy_side_part", "ponytail_high")  # short, long and wavy, gathered
BAND_MM = 12.0  # the database's diffusion band (BuildParams.diffusion_band_mm)


@pytest.fixture(scope="module")
def standard(tmp_path_factory):
    from hairgraph.cache import Cache
    from hairgraph.node import Context
    from hairgraph.standard import load_standard, standard_geometry

    tmp = tmp_path_factory.mktemp("tolerance")
    ctx = Context(node="db", inputs={}, params={}, workdir=tmp / "work",
                  memo_store=Cache(tmp / "cache").memo_store(),
                  memo_prefix={"type": "test", "version": 1})
    ctx.workdir.mkdir()
    return load_standard(standard_geometry(ctx, ROOTS, 0))


def _angles(a, b):
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def _regrow(field, roots, sdf, length):
    grown = grow_strands(field, roots.positions, roots.normals, samples=SAMPLES,
                         sdf=sdf.sample, max_length_mm=1.05 * length)
    return grown.points[grown.valid]


@pytest.mark.parametrize("style", STYLES)
def test_the_coarse_to_fine_field_matches_the_full_solve(standard, style):
    head, roots, sdf = standard
    hair = generate_style(CATALOGUE[style], head, roots, sdf, samples=SAMPLES)
    x = hair.points[hair.valid]
    grid = Grid.around(np.concatenate([x.reshape(-1, 3), head.vertices]), 2.0, pad_mm=10.0,
                       symmetric_x=True, align=4)
    inside = head_inside(sdf, grid, head.vertices)
    reference = field_from_strands(x, None, grid, head_inside=inside, diffusion="harmonic",
                                   band_mm=BAND_MM)
    fast = field_from_strands(x, None, grid, head_inside=inside, band_mm=BAND_MM)

    occ = reference.occupancy
    iou = (occ & fast.occupancy).sum() / (occ | fast.occupancy).sum()
    assert iou >= 0.98
    np.testing.assert_array_equal(fast.known, reference.known)
    error = _angles(fast.direction[occ], reference.direction[occ])
    filled = (occ & ~reference.known)[occ]  # the voxels the fill decides
    assert filled.sum() > 1000
    assert error.mean() < 2.0 and error[filled].mean() < 2.0

    length = float(np.linalg.norm(np.diff(x, axis=1), axis=-1).sum(axis=1).max())
    a, b = (_regrow(f, roots, sdf, length) for f in (reference, fast))
    assert len(a) > 0.5 * ROOTS and abs(len(a) - len(b)) < 0.02 * ROOTS
    pa, pb = a.reshape(-1, 3), b.reshape(-1, 3)
    closest = 0.5 * (cKDTree(pb).query(pa)[0].mean() + cKDTree(pa).query(pb)[0].mean())
    print(f"{style}: IoU {iou:.4f}, direction {error.mean():.3f}° (filled "
          f"{error[filled].mean():.3f}°), {len(a)} vs {len(b)} strands, {closest:.3f} mm")
    assert closest < 1.0  # mm
