"""Regrowing procedural styles from their own 3D orientation fields (issue 3 criterion:
mean closest-point distance to the source strands <= 2 mm on at least three styles)."""

import numpy as np
import pytest

from hairgraph.hair.field import field_from_strands
from hairgraph.hair.grid import Grid
from hairgraph.hair.grow import grow_strands, mean_closest_point_distance
from hairgraph.hair.head import build_standard_head, head_sdf_grid
from hairgraph.hair.roots import scalp_roots
from hairgraph.hair.styles import CATALOGUE, generate_style


@pytest.fixture(scope="module")
def setup():
    head = build_standard_head()
    roots = scalp_roots(head, count=2000, seed=0)
    sdf = head_sdf_grid(head, spacing_mm=2.0, pad_mm=40.0)
    return head, roots, sdf


@pytest.mark.parametrize("style", ["bob_chin", "crew_cut_side_part", "shoulder_wavy_side_part"])
def test_regrown_style_matches_its_source(setup, style):
    head, roots, sdf = setup
    src = generate_style(CATALOGUE[style], head, roots, sdf, samples=100)
    pts = src.points[src.valid]
    grid = Grid.around(np.concatenate([pts.reshape(-1, 3), head.vertices]), 2.0, pad_mm=10.0)
    field = field_from_strands(pts, None, grid)
    grown = grow_strands(field, roots.positions[src.valid], roots.normals[src.valid],
                         samples=100, sdf=sdf.sample,
                         max_length_mm=1.05 * float(src.length_mm[src.valid].max()))
    assert grown.valid.mean() > 0.9  # almost every root grows a strand again
    distance = mean_closest_point_distance(grown.points[grown.valid], pts)
    assert distance <= 2.0, f"{style}: {distance:.2f} mm"  # measured 0.86, 0.93, 1.37 mm
